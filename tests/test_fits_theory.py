"""Decay-law fits on known inputs, and the quasi-particle collision model."""

import numpy as np
import pytest

from openmm_granular.analysis.ensemble import combined_error, ensemble_mean, mean_and_error, on_grid
from openmm_granular.analysis.fits import (effective_samples, fit_exponential, fit_power_law,
                                  fit_regimes, usable_errors)
from openmm_granular.analysis.theory import (collision_model_energy, collision_model_rate,
                                    energy_scaling, ratio_variance, reflected_energy,
                                    shock_exponents, transmitted_energy)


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


def _two_regimes(x, crossover=60.0, rate=0.01):
    """Exponential up to the crossover, then a power law x^{-1/2} continuing it smoothly."""
    early = np.exp(-rate * x)
    # match value and log-slope at the crossover: -rate = -r / x_c fixes the origin shift
    r = 0.5
    x_shift = r / rate - crossover
    shifted = np.maximum(x + x_shift, crossover + x_shift)  # the late law only from x_c on
    late = np.exp(-rate * crossover) * (shifted / (crossover + x_shift)) ** -r
    return np.where(x < crossover, early, late), r


def test_regimes_are_found_where_the_law_changes():
    x = np.arange(1.0, 400.0)
    y = np.where(x < 100, np.exp(-0.01 * x), np.exp(-1.0) * (x / 100) ** -2.0)
    regimes = fit_regimes(x, y)
    assert regimes.model == "both"
    assert regimes.crossover == pytest.approx(100, abs=1)
    assert regimes.exponential.value == pytest.approx(0.01, rel=1e-6)
    assert regimes.power.value == pytest.approx(2.0, rel=1e-6)
    assert regimes.exponential.x_range[1] < regimes.crossover == regimes.power.x_range[0]


def test_regime_selection_with_noise_is_deterministic_and_honest():
    rng = np.random.default_rng(3)
    x = np.arange(5.0, 500.0, 2.0)
    exp_only = 2.0 * np.exp(-0.004 * x) * np.exp(0.01 * rng.standard_normal(x.size))
    power_only = 3.0 * x**-0.5 * np.exp(0.01 * rng.standard_normal(x.size))
    # a single law is not split into two regimes
    assert fit_regimes(x, exp_only).model == "exponential"
    only = fit_regimes(x, power_only)
    assert only.model == "power" and only.exponential is None
    assert abs(only.power.value - 0.5) < 3 * only.power.error
    # the same input gives the same answer
    both, _ = _two_regimes(x, crossover=150.0, rate=0.005)
    noisy = both * np.exp(0.005 * rng.standard_normal(x.size))
    found = fit_regimes(x, noisy)
    assert found == fit_regimes(x.copy(), noisy.copy())
    assert found.model == "both" and 100 < found.crossover < 250


def test_regime_errors():
    with pytest.raises(ValueError, match="min_points"):
        fit_regimes(np.arange(1.0, 20.0), np.ones(19), min_points=2)
    with pytest.raises(ValueError, match="empty profile"):
        fit_regimes([], [])


def test_a_fit_is_weighted_only_when_every_point_has_an_error():
    np.testing.assert_array_equal(usable_errors([0.1, 0.2]), [0.1, 0.2])
    for bad in ([0.1, np.nan], [0.1, 0.0], [0.1, -1.0], []):
        assert usable_errors(bad) is None


def test_growth_exponent_of_the_front():
    x = np.arange(10.0, 300.0)
    fit = fit_power_law(x, 7.0 * x**1.1, growth=True)
    assert fit.kind == "growth" and fit.value == pytest.approx(1.1)
    np.testing.assert_allclose(fit(x), 7.0 * x**1.1)


def test_shock_exponents_of_the_similarity_solution():
    beta, r = shock_exponents(2.5)
    assert (beta, r) == pytest.approx((11 / 10, 1 / 2))
    assert shock_exponents(3.0) == pytest.approx((7 / 6, 0.5))  # q = 3: t ~ x^{7/6}
    with pytest.raises(ValueError, match="alpha"):
        shock_exponents(2.0)


def test_energy_scaling_of_pressure_and_sound():
    assert energy_scaling(2.5) == pytest.approx((3 / 5, 1 / 10))  # E ~ P^{5/3}, c ~ E^{1/10}
    assert energy_scaling(3.0) == pytest.approx((2 / 3, 1 / 6))
    with pytest.raises(ValueError, match="alpha"):
        energy_scaling(1.5)


def test_ratio_variance_is_twice_the_mass_variance():
    rng = np.random.default_rng(1)
    masses = 1.0 + 0.05 * rng.standard_normal((50, 2000))
    assert ratio_variance(masses) == pytest.approx(2 * 0.05**2, rel=0.05)


def test_ensemble_mean_and_errors():
    curves = np.array([[1.0, 2.0, np.nan], [3.0, 4.0, 5.0]])
    m = ensemble_mean(curves)
    np.testing.assert_allclose(m.mean, [2.0, 3.0, 5.0])
    np.testing.assert_allclose(m.error[:2], [1.0, 1.0])  # s = √2, /√2
    assert np.isnan(m.error[2]) and list(m.count) == [2, 2, 1]
    assert mean_and_error([1.0, 3.0]) == pytest.approx((2.0, 1.0))
    np.testing.assert_allclose(on_grid([3.0, 1.0, 2.0], [30.0, 10.0, 20.0], [0.5, 1.5, 2.5, 4]),
                               [np.nan, 15.0, 25.0, np.nan])
    assert combined_error(0.1, np.nan) == 0.1 and combined_error(0.1, 0.3) == 0.3
    with pytest.raises(ValueError, match="no finite values"):
        mean_and_error([np.nan])


def test_correlated_noise_is_not_read_as_a_change_of_law():
    """Neighbouring bins are correlated; the criterion counts effective samples."""
    rng = np.random.default_rng(11)
    x = np.arange(10.0, 300.0)
    chosen = []
    for _ in range(20):
        noise = np.zeros(x.size)
        for i in range(1, x.size):  # AR(1), ρ = 0.8, like a pulse a few bins wide
            noise[i] = 0.8 * noise[i - 1] + 0.01 * rng.standard_normal()
        chosen.append(fit_regimes(x, np.exp(-0.002 * x + noise)).model)
    assert chosen.count("exponential") >= 17
    white = rng.standard_normal(1000)
    assert effective_samples(white) == pytest.approx(1000, rel=0.1)
    ar = np.convolve(white, np.ones(10), "same")  # a 10-bin moving sum
    assert effective_samples(ar) < 300


def test_weighted_power_law_error_is_not_shrunk_by_a_chance_alignment():
    """Three points exactly on a law: OLS says ±0; with their errors the exponent's error
    is the one propagated from them, and wider when the points scatter beyond them."""
    e = np.array([1.0, 3.0, 10.0])
    c = 0.5 * e**0.125
    sigma = 0.01 * c  # 1 % on each point
    exact = fit_power_law(e, c, growth=True)
    assert exact.value == pytest.approx(0.125, abs=1e-12) and exact.error < 1e-12
    weighted = fit_power_law(e, c, growth=True, y_error=sigma)
    u = np.log(e)
    propagated = 0.01 / np.sqrt(np.sum((u - u.mean()) ** 2))  # equal weights in log c
    assert weighted.value == pytest.approx(0.125, abs=1e-12)
    assert weighted.error == pytest.approx(propagated, rel=1e-12)
    # scatter of 5 % against 1 % errors: χ²/dof > 1 scales the error up, to at least OLS's
    rng = np.random.default_rng(4)
    noisy = 0.5 * np.geomspace(1, 10, 8) ** 0.125 * (1 + 0.05 * rng.standard_normal(8))
    x = np.geomspace(1, 10, 8)
    ols = fit_power_law(x, noisy, growth=True)
    wls = fit_power_law(x, noisy, growth=True, y_error=0.01 * noisy)
    assert wls.error == pytest.approx(ols.error, rel=1e-9)  # equal weights: the same scale
    assert wls.error > 0.01 / np.sqrt(np.sum((np.log(x) - np.log(x).mean()) ** 2))
    with pytest.raises(ValueError, match="y_error must be finite and > 0"):
        fit_power_law(e, c, y_error=[0.1, 0.0, 0.1])
    with pytest.raises(ValueError, match="shape of y"):
        fit_power_law(e, c, y_error=[0.1, 0.1])


def test_local_exponents_follow_a_drifting_exponent_and_average_members():
    from openmm_granular.analysis.local import ensemble_local_exponents, local_exponents

    n = np.arange(10.0, 1600.0)
    r = 0.3 + 0.2 * np.log(n / 10) / np.log(160)   # r drifts from 0.3 to 0.5
    amplitude = np.exp(-np.cumsum(r / n))           # d ln A / d ln n = -r(n)
    local = local_exponents(n, amplitude, width=2.0)
    expected = 0.3 + 0.2 * np.log(local.centre / 10) / np.log(160)
    np.testing.assert_allclose(local.value, expected, atol=0.01)
    assert np.all(np.diff(local.value) > 0)
    rng = np.random.default_rng(0)
    members = amplitude * np.exp(0.02 * rng.standard_normal((5, n.size)))
    ensemble = ensemble_local_exponents(n, members, width=2.0)
    assert ensemble.members.shape == (5, ensemble.centre.size)
    assert np.all(ensemble.error >= ensemble.spread)
    assert np.all(np.abs(ensemble.value - expected[:ensemble.centre.size]) < 5 * ensemble.error
                  + 0.01)
    beta = local_exponents(n, 2.0 * n ** 1.1, growth=True)
    np.testing.assert_allclose(beta.value, 1.1, rtol=1e-9)


def test_local_exponents_refuse_bad_windows():
    from openmm_granular.analysis.local import local_exponents, windows

    with pytest.raises(ValueError, match="width=1"):
        windows(1.0, 10.0, width=1.0)
    with pytest.raises(ValueError, match="step=0.5"):
        windows(1.0, 10.0, step=0.5)
    with pytest.raises(ValueError, match="0 < x_min < x_max"):
        windows(0.0, 10.0)
    with pytest.raises(ValueError, match="one length"):
        local_exponents(np.arange(1.0, 5.0), np.ones(3))
