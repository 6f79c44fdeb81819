"""Online identification of the driver the machine shares the car with (docs/identification.md)."""

from .identifier import DriverIdentifier, IdentificationRecord, IdentifierConfig, identification_summary

__all__ = ["DriverIdentifier", "IdentificationRecord", "IdentifierConfig", "identification_summary"]
