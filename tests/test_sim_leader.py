"""Leader profiles and CSV input."""

from pathlib import Path

import numpy as np
import pytest

from hm_controller.sim.drivers import load_recorded_commands
from hm_controller.sim.leader import HardBrake, SinusoidSpeed, load_speed_profile
from hm_controller.validation import ParameterError

DATA = Path(__file__).parent / "data"


def test_sinusoid_lead_in_has_zero_mean_displacement():
    A, T, t0 = 1.0, 18.0, 5.0
    dt = 0.001
    t = np.arange(0.0, t0 + 0.5 * T + 10 * T, dt)
    for lead_in, expect in ((True, 0.0), (False, A * T / (2 * np.pi))):
        p = SinusoidSpeed(10.0, A, T, t0, lead_in=lead_in)
        v = p.speed(t)
        disp = np.cumsum(v - 10.0) * dt                   # x_0(t) - v_c t
        start = t0 + (0.5 * T if lead_in else 0.0)
        steady = t >= start
        assert np.mean(disp[steady]) == pytest.approx(expect, abs=2e-3)
        assert np.max(np.abs(np.diff(v))) < 2 * np.pi * A / T * dt * 1.01   # continuous speed
        assert v.max() == pytest.approx(10.0 + A, abs=1e-6)


def test_sinusoid_burst_ends():
    p = SinusoidSpeed(10.0, 1.0, 10.0, 5.0, n_periods=2)
    assert np.all(p.speed(np.array([0.0, 25.0, 40.0])) == 10.0)
    assert p.speed(np.array([7.5]))[0] == pytest.approx(11.0)


def test_hard_brake():
    p = HardBrake(10.0, 2.0, -5.0, 0.0)
    np.testing.assert_allclose(p.speed(np.array([0.0, 2.0, 3.0, 4.0, 10.0])), [10, 10, 5, 0, 0])


def test_csv_profile_interpolates_and_holds():
    p = load_speed_profile(DATA / "sim_leader_profile.csv")
    np.testing.assert_allclose(p.speed(np.array([0.0, 6.5, 10.0, 40.0])), [10.0, 8.5, 7.0, 10.0])
    assert p.duration == 30.0


@pytest.mark.parametrize("name, match", [
    ("sim_profile_bad_text.csv", "line 3: column 'speed' must be a number"),
    ("sim_profile_bad_time.csv", "strictly increasing"),
    ("sim_profile_bad_header.csv", "must have columns"),
    ("does_not_exist.csv", "cannot be read"),
])
def test_malformed_csv_profiles(name, match):
    with pytest.raises(ParameterError, match=match):
        load_speed_profile(DATA / name)


def test_negative_speed_and_short_table(tmp_path):
    f = tmp_path / "neg.csv"
    f.write_text("time,speed\n0,1\n1,-2\n")
    with pytest.raises(ParameterError, match=r"line 3: column 'speed' must lie in \[0, 100\], got -2"):
        load_speed_profile(f)
    f.write_text("time,speed\n0,1\n")
    with pytest.raises(ParameterError, match="at least 2 data rows"):
        load_speed_profile(f)


def test_recorded_commands(tmp_path):
    f = tmp_path / "rec.csv"
    f.write_text("time,u1,u2\n0,0,1\n2,-2,1\n")
    rec = load_recorded_commands(f)
    np.testing.assert_allclose(rec.at(1.0, 2), [-1.0, 1.0])
    with pytest.raises(ParameterError, match="command columns"):
        rec.at(1.0, 3)
    f.write_text("time,x\n0,0\n2,1\n")
    with pytest.raises(ParameterError, match="u1..un"):
        load_recorded_commands(f)


def test_physical_ranges_bom_and_directories(tmp_path):
    f = tmp_path / "big.csv"
    f.write_text("time,speed\n0,1\n1,1e300\n")
    with pytest.raises(ParameterError, match="must lie in"):
        load_speed_profile(f)
    f.write_text("time,speed\n-5,1\n1,2\n")
    with pytest.raises(ParameterError, match="column 'time' must lie in"):
        load_speed_profile(f)
    f.write_text("time,u\n0,0\n1,1e300\n")
    with pytest.raises(ParameterError, match="column 'u' must lie in"):
        load_recorded_commands(f)
    f.write_bytes("\ufefftime,speed\n0,10\n5,8\n".encode("utf-8"))   # written by spreadsheet programs
    assert load_speed_profile(f).speed(np.array([5.0]))[0] == 8.0
    with pytest.raises(ParameterError, match="is a directory"):
        load_speed_profile(tmp_path)
