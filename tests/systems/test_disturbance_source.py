import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from tia_drake.disturbance import DisturbanceProfile
from tia_drake.scenario import AxisMotion, Disturbance
from tia_drake.systems.disturbance_source import DisturbanceSource

AXES = ("x", "y", "yaw")


def test_none_is_zero():
    q, v = DisturbanceProfile(Disturbance(), AXES)(1.234)
    assert np.all(q == 0) and np.all(v == 0)


def test_sinusoid_matches_formula_and_units():
    d = Disturbance(kind="sinusoid", axes={"x": AxisMotion(0.03, 2.0, 90.0), "yaw": AxisMotion(5.0, 0.5, 0.0)})
    profile = DisturbanceProfile(d, AXES)
    t = 0.37
    q, v = profile(t)
    assert q[0] == pytest.approx(0.03 * np.sin(2 * np.pi * 2.0 * t + np.pi / 2))
    assert q[1] == 0.0
    assert q[2] == pytest.approx(np.radians(5.0) * np.sin(np.pi * t))
    assert v[0] == pytest.approx(0.03 * 4 * np.pi * np.cos(4 * np.pi * t + np.pi / 2))


def test_noise_is_seeded_band_limited_and_has_the_sinusoid_rms():
    d = Disturbance(kind="noise", axes={"x": AxisMotion(0.03)}, band=[0.5, 2.0])
    t = np.arange(0, 200, 0.01)
    q = np.array([DisturbanceProfile(d, AXES, seed=7)(ti)[0][0] for ti in t])
    again = np.array([DisturbanceProfile(d, AXES, seed=7)(ti)[0][0] for ti in t[:50]])
    other = np.array([DisturbanceProfile(d, AXES, seed=8)(ti)[0][0] for ti in t[:50]])
    np.testing.assert_array_equal(q[:50], again)
    assert not np.allclose(q[:50], other)
    assert np.sqrt(np.mean(q**2)) == pytest.approx(0.03 / np.sqrt(2), rel=0.1)
    spectrum = np.abs(np.fft.rfft(q)) ** 2
    freqs = np.fft.rfftfreq(len(q), 0.01)
    in_band = spectrum[(freqs >= 0.45) & (freqs <= 2.05)].sum()
    assert in_band / spectrum.sum() > 0.99


def test_velocity_is_the_derivative_of_position():
    d = Disturbance(kind="noise", axes={"x": AxisMotion(0.03), "yaw": AxisMotion(4.0)})
    profile = DisturbanceProfile(d, AXES, seed=1)
    h = 1e-6
    numeric = (profile(1.0 + h)[0] - profile(1.0 - h)[0]) / (2 * h)
    np.testing.assert_allclose(profile(1.0)[1], numeric, rtol=1e-5, atol=1e-9)


def test_system_output_follows_time():
    d = Disturbance(kind="sinusoid", axes={"y": AxisMotion(0.02, 1.0, 0.0)})
    system = DisturbanceSource(DisturbanceProfile(d, AXES))
    assert system.get_output_port().size() == 6
    simulator = Simulator(system)
    simulator.AdvanceTo(0.25)
    out = system.get_output_port().Eval(simulator.get_context())
    assert out[1] == pytest.approx(0.02)  # sin(pi/2)
    assert out[4] == pytest.approx(0.0, abs=1e-12)
