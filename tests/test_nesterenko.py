"""Nesterenko's solitary wave in a uniform Hertz chain, simulated by the engine."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.reports.state import read_state
from openmm_granular.analysis.theory import nesterenko_speed

N_BEADS = 70
TRACK = slice(30, 60)  # beads well after the leading wave has separated from its tail


def _solitary_wave(impact_speed, platform="Reference"):
    """Peak times, peak velocities and a snapshot of the leading wave in a chain."""
    p = g.chain(N_BEADS)
    dt = g.default_timestep(impact_speed, p.masses)
    sim = g.make_simulation(p, dt=dt, platform=platform)
    g.set_velocities(sim, g.impulse_velocities(p, impact_speed))
    stride = 4
    # times scale as U_p^{-1/5}: run until the wave is near bead 65
    t_end = 66.0 / nesterenko_speed(0.7 * impact_speed)
    times, v = [], []
    while sim.context.getState().getTime()._value < t_end:
        sim.step(stride)
        snap = read_state(sim)
        times.append(snap.time)
        v.append(snap.velocities[:, 0])
    times, v = np.array(times), np.array(v)
    beads = np.arange(N_BEADS)[TRACK]
    peak_t, peak_v = [], []
    for n in beads:
        k = int(np.argmax(v[:, n]))
        y0, y1, y2 = v[k - 1:k + 2, n]
        shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)  # parabola through the peak
        peak_t.append(times[k] + shift * (times[1] - times[0]))
        peak_v.append(y1 - 0.25 * (y0 - y2) * shift)
    # the wave's extent when bead 45 peaks: beads moving faster than 1e-3 of the peak
    k = int(np.argmax(v[:, 45]))
    extent = int(np.sum(v[k] > 1e-3 * v[k, 45]))
    return np.array(peak_t), np.array(peak_v), extent, beads


@pytest.fixture(scope="module")
def waves():
    speeds = np.logspace(-2, 0, 5)
    return speeds, [_solitary_wave(u) for u in speeds]


def test_wave_speed_scales_as_v_max_to_the_one_fifth(waves):
    speeds, results = waves
    vs, vm = [], []
    for peak_t, peak_v, _, beads in results:
        slope = np.polyfit(peak_t, beads, 1)[0]  # grains per τ, bead spacing σ
        vs.append(slope)
        vm.append(peak_v.mean())
        assert peak_v.std() / peak_v.mean() < 1e-3  # a steady, non-dispersing pulse
    fit, cov = np.polyfit(np.log(vm), np.log(vs), 1, cov=True)
    exponent, err = fit[0], np.sqrt(cov[0, 0])
    assert exponent == pytest.approx(0.200, abs=0.005), (exponent, err)
    # Nesterenko's long-wavelength prefactor, V_s = (16/25)^{1/5} c^{4/5} v_m^{1/5}
    np.testing.assert_allclose(vs, nesterenko_speed(np.array(vm)), rtol=0.02)


def test_wave_support_is_about_five_grains_at_every_amplitude(waves):
    _, results = waves
    extents = [r[2] for r in results]
    assert len(set(extents)) == 1, extents
    assert 4 <= extents[0] <= 7
