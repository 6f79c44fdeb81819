"""FMI 2.0 / 3.0 co-simulation FMUs of the shared controller, vehicle, driver and leader: build, masters, SSP."""
