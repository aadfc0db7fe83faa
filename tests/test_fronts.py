"""Pulse and front tracking, on analytic profiles and on a real chain run."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.analysis.fronts import arrivals, track_front, track_pulse
from openmm_granular.analysis.theory import nesterenko_speed


def test_pulse_and_front_of_an_analytic_moving_profile():
    x = np.arange(0.5, 200.0)
    time = np.linspace(0, 100, 1001)
    speed, amp = 1.3, 0.7
    center = 10 + speed * time[:, None]
    kappa = np.sqrt(10) / 5
    shape = np.where(np.abs(kappa * (x - center)) < np.pi / 2, np.cos(kappa * (x - center)) ** 4, 0)
    vx = amp * shape + 0.05 * amp * np.exp(-((x - 0.5 * center) / 5) ** 2)  # a small trailing wave
    track = track_pulse(x, time, vx)
    assert np.polyfit(time, track.position, 1)[0] == pytest.approx(speed, rel=1e-3)
    # per report, a parabola through log v of 3 bins: a few per cent for a 5-bin pulse
    # (arrivals() gives the precise amplitude, below and in the chain test)
    assert np.nanmax(np.abs(track.amplitude / amp - 1)) < 0.05
    front, jump = track_front(x, vx, level=0.01 * amp)
    assert np.all(np.diff(front) > 0) and np.nanmax(np.abs(jump / amp - 1)) < 0.2
    t_peak, v_peak = arrivals(time, vx)
    inside = (x > 20) & (x < 130)
    assert np.polyfit(t_peak[inside], x[inside], 1)[0] == pytest.approx(speed, rel=1e-3)
    np.testing.assert_allclose(v_peak[inside], amp, rtol=0.01)


def test_tracking_errors():
    with pytest.raises(ValueError, match="empty profile"):
        track_pulse(np.arange(2.0), np.arange(3.0), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="threshold=1.5"):
        track_pulse(np.arange(5.0), np.arange(3.0), np.zeros((3, 5)), threshold=1.5)
    with pytest.raises(ValueError, match="level=0"):
        track_front(np.arange(5.0), np.zeros((3, 5)), level=0)


def test_uniform_chain_pulse_is_steady_over_200_grains_at_the_nesterenko_speed():
    p = g.chain(240, room=(1.0, 5.0))
    u = 0.01
    run = g.run_impulse(p, u, duration=530.0, interval=20, platform="CPU")
    b = run.streams["bins"]
    t_peak, v_peak = arrivals(b["time"], b["vx"])
    beads = slice(20, 220)  # 200 grains, once the leading wave has separated
    amplitude = v_peak[beads]
    assert amplitude.std() / amplitude.mean() < 0.005
    assert (amplitude.max() - amplitude.min()) / amplitude.mean() < 0.01
    speed = np.polyfit(t_peak[beads], run.bins.centers[beads], 1)[0]
    # the engine's Nesterenko test measures V_s = 0.9922 V_Nesterenko(v_m)
    assert speed / nesterenko_speed(amplitude.mean()) == pytest.approx(0.9922, abs=0.003)
    track = track_pulse(run.bins.centers, b["time"], b["vx"], kinetic=b["kinetic_bin"],
                        potential=b["potential_bin"])
    x0 = p.positions[0, 0]
    sel = (track.position - x0 > 20) & (track.position - x0 < 220)
    energy = track.energy[sel]
    assert energy.std() / energy.mean() < 1e-3  # the solitary wave keeps its energy
    assert energy.mean() == pytest.approx(0.5 * u**2, rel=0.01)  # ~all of the impulse
