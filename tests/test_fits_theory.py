"""Decay-law fits on known inputs, and the quasi-particle collision model."""

import numpy as np
import pytest

from openmm_granular.fits import fit_exponential, fit_power_law
from openmm_granular.theory import (collision_model_energy, collision_model_rate,
                                    reflected_energy, transmitted_energy)


def test_exact_laws_are_recovered_exactly():
    n = np.arange(1, 200.0)
    fit = fit_exponential(n, 3.0 * np.exp(-0.0125 * n))
    assert fit.value == pytest.approx(0.0125, rel=1e-10) and fit.prefactor == pytest.approx(3.0)
    assert fit.error < 1e-12 and fit.n_points == n.size
    power = fit_power_law(n, 2.0 * n**-0.5, x_range=(10, 100))
    assert power.value == pytest.approx(0.5, rel=1e-10) and power.n_points == 91
    assert power.x_range == (10, 100)
    np.testing.assert_allclose(power(n), 2.0 * n**-0.5)


@pytest.mark.parametrize("fit, law, true", [
    (fit_exponential, lambda x, p: 2.0 * np.exp(-p * x), 0.01),
    (fit_power_law, lambda x, p: 5.0 * x**-p, 0.5),
])
def test_noisy_laws_are_recovered_within_their_stated_uncertainty(fit, law, true):
    x = np.linspace(1, 300, 60)
    rng = np.random.default_rng(42)
    z = []
    for _ in range(200):
        y = law(x, true) * np.exp(0.02 * rng.standard_normal(x.size))
        f = fit(x, y)
        z.append((f.value - true) / f.error)
    z = np.array(z)
    assert abs(z.mean()) < 0.25  # unbiased
    assert 0.85 < z.std() < 1.15  # the stated error is the real scatter
    assert np.mean(np.abs(z) < 2) == pytest.approx(0.95, abs=0.04)


def test_fit_errors_name_the_problem():
    with pytest.raises(ValueError, match="empty profile"):
        fit_exponential([], [])
    with pytest.raises(ValueError, match=r"x_range=\(5, 6\) holds 2 points"):
        fit_exponential(np.arange(10.0), np.ones(10), x_range=(5, 6))
    with pytest.raises(ValueError, match="y must be > 0"):
        fit_power_law(np.arange(1, 10.0), -np.ones(9))
    with pytest.raises(ValueError, match="x must be > 0"):
        fit_power_law(np.arange(0, 10.0), np.ones(10))


def test_collision_model_fractions():
    a = np.array([0.8, 1.0, 1.25])
    np.testing.assert_allclose(transmitted_energy(a) + reflected_energy(a), 1.0)
    assert transmitted_energy(1.0) == 1.0
    np.testing.assert_allclose(transmitted_energy(0.8), transmitted_energy(1.25))  # A ↔ 1/A
    with pytest.raises(ValueError, match="mass ratio"):
        transmitted_energy(-1.0)


def test_collision_model_decay_matches_its_small_disorder_rate():
    eps = 0.05
    rng = np.random.default_rng(0)
    masses = 1.0 + eps * rng.standard_normal((4000, 401))
    mean = collision_model_energy(masses).mean(axis=0)
    assert mean[0] == 1.0
    fit = fit_exponential(np.arange(401), mean)
    # exp(-n ε_A²/4) with ε_A² ≈ 2ε² for independent masses
    assert fit.value == pytest.approx(collision_model_rate(eps), rel=0.05)
