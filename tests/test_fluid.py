"""The fluctuating state: drift removal, the disintegration criterion, block averages."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.analysis.fluid import block_average, disintegration_time, pulse_contrast, remove_drift


def test_impulse_in_a_periodic_box_without_drift():
    p = g.hexagonal(20, 4, mass_disorder=0.2, seed=3, periodic_x=True)
    run = g.run_impulse(p, 0.01, steps=2000, interval=100, platform="CPU", remove_drift=True)
    momentum = run.streams["thermo"]["momentum"]
    # the boost leaves no net momentum (float32 forces on CPU: ~1e-7 of the impulse's)
    assert np.abs(momentum).max() < 1e-5 * 0.01 * p.masses.sum()
    assert run.parameters["remove_drift"] is True
    v = remove_drift(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([1.0, 3.0]))
    np.testing.assert_allclose(v, [[0.75, 0.0], [-0.25, 0.0]])
    with pytest.raises(ValueError, match="periodic in x"):
        g.run_impulse(g.hexagonal(20, 4), 0.01, steps=10, remove_drift=True)


def test_disintegration_is_when_the_pulse_sinks_into_the_noise():
    rng = np.random.default_rng(0)
    n_t, n_bins = 200, 100
    time = np.arange(n_t, dtype=float)
    noise = 0.01 * rng.standard_normal((n_t, n_bins))
    pulse = np.zeros((n_t, n_bins))
    amplitude = np.exp(-time / 20.0)  # a pulse decaying into a noise of rms 0.01
    pulse[np.arange(n_t), (time % n_bins).astype(int)] = amplitude
    vx = pulse + noise
    t = disintegration_time(time, vx)
    threshold = 1.5 * np.sqrt(2 * np.log(n_bins))
    from scipy.ndimage import median_filter

    # the running median over 10 reports stays below; single noise spikes may not
    median = median_filter(pulse_contrast(vx), size=10, mode="nearest")
    assert np.all(median[time >= t] < threshold) and median[time < t][-1] >= threshold
    # the pulse sinks below ~4.6 noise rms near t = 20 ln(100/4.6) ≈ 62
    assert 40 < t < 80
    with pytest.raises(ValueError, match="still distinguishable"):
        disintegration_time(time[:30], vx[:30])


def test_block_average_error_matches_the_scatter_of_means():
    rng = np.random.default_rng(5)
    means, errors = [], []
    for _ in range(200):
        x = np.zeros(4000)
        for i in range(1, x.size):  # correlated: AR(1), ρ = 0.9, mean 0
            x[i] = 0.9 * x[i - 1] + rng.standard_normal()
        m, e = block_average(3.0 + x, blocks=10)
        means.append(m)
        errors.append(e)
    means = np.array(means)
    assert means.mean() == pytest.approx(3.0, abs=0.05)
    # the block error is the real scatter of the mean (naive σ/√n would be 4.4× too small)
    assert np.mean(errors) == pytest.approx(means.std(), rel=0.15)
    with pytest.raises(ValueError, match="blocks"):
        block_average(np.ones(5), blocks=10)


def test_analysis_of_a_short_fluctuating_run():
    p = g.hexagonal(24, 4, mass_disorder=0.3, mass_distribution="truncated", seed=1,
                    periodic_x=True)
    u = 0.02
    run = g.run_impulse(p, u, duration=1000.0, interval=100, n_max=4, current_interval=20,
                        platform="CPU", remove_drift=True)
    from openmm_granular.analysis.fluid import analyse

    result = analyse(run, t_start=300.0, segment=256)
    injected = run.streams["thermo"]["total"][0]
    pressure, error = result["pressure"]
    assert pressure > 0 and 0 < error < pressure  # a zero-pressure packing now pushes back
    temperature, _ = result["temperature"]
    assert 0 < temperature < injected / p.n  # part of the energy is potential
    # the two parts of the pressure: the kinetic one is the ideal gas's n T / A in 2D
    contact, kinetic = result["contact_pressure"][0], result["kinetic_pressure"][0]
    assert contact > 0 and kinetic > 0 and contact + kinetic == pytest.approx(pressure, rel=1e-12)
    assert kinetic == pytest.approx(p.n * temperature / np.prod(p.box), rel=1e-9)
    for branch in ("longitudinal", "transverse"):
        d = result[branch]["dispersion"]
        assert d.k.size == 4 and d.resolution > 0
        # either a sound speed or the reason there is none
        assert result[branch]["sound_speed"] is not None or "no_sound" in result[branch]
    with pytest.raises(ValueError, match="no 'currents' stream"):
        analyse(g.run_impulse(p, u, steps=200, platform="CPU", remove_drift=True))
