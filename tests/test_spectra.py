"""Current correlations and spectra on synthetic series with known answers."""

import numpy as np
import pytest
from scipy.signal import lfilter

from openmm_granular.analysis.modes import fit_peak
from openmm_granular.analysis.spectra import (autocorrelation, longitudinal, power_spectrum,
                                              transverse)


def _oscillator(rng, omega, gamma, n, dt):
    """A stochastically driven damped oscillator z' = (iω_0 - Γ) z + noise (complex AR(1)).

    Its spectrum is a Lorentzian at ω_0 with half-width Γ (for Γ dt, |ω - ω_0| dt ≪ 1).
    """
    a = np.exp((1j * omega - gamma) * dt)
    noise = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    return lfilter([1.0], [1.0, -a], noise)


def test_fft_autocorrelation_equals_the_direct_time_origin_average():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((60, 3)) + 1j * rng.standard_normal((60, 3))
    lags = 20
    direct = np.array([np.mean(np.conj(x[: 60 - t]) * x[t:], axis=0) for t in range(lags + 1)])
    np.testing.assert_allclose(autocorrelation(x, lags), direct, rtol=1e-12, atol=1e-12)
    real = x.real[:, 0]
    assert np.isrealobj(autocorrelation(real, 5))
    with pytest.raises(ValueError, match="max_lag=60"):
        autocorrelation(x, 60)
    with pytest.raises(ValueError, match="1 reports"):
        autocorrelation(x[:1])


def test_two_damped_oscillators_are_recovered_within_two_per_cent():
    rng = np.random.default_rng(7)
    # the relative error of Γ is ~ (Γ T)^{-1/2}: T = 4e5 τ makes it < 1 % here
    dt, n = 0.1, 2**22
    modes = [(1.0, 0.05), (5.0, 0.1)]  # far apart: one's tail is not the other's background
    z = sum(_oscillator(rng, w, g, n, dt) for w, g in modes)
    spectrum = power_spectrum(z, dt, segment=16384)  # Δω ≈ Γ/13: window broadening < 1 %
    assert spectrum.resolution == pytest.approx(2 * np.pi / (16384 * dt))
    for (w0, g0), window in zip(modes, [(0.5, 1.5), (4.0, 6.0)]):
        peak = fit_peak(spectrum.omega, spectrum.power, window=window,
                        resolution=spectrum.resolution)
        assert peak.omega == pytest.approx(w0, rel=0.02)
        assert peak.half_width == pytest.approx(g0, rel=0.02)
        assert abs(peak.half_width - g0) < 3 * peak.half_width_error
        assert peak.resolved


def test_spectrum_normalisation_and_folding():
    rng = np.random.default_rng(1)
    dt = 0.05
    z = _oscillator(rng, -3.0, 0.2, 2**16, dt)  # a wave running the other way: ω < 0
    s = power_spectrum(z, dt)
    # ∫ P dω / 2π = ⟨|z|²⟩ (Parseval, density scaling)
    assert np.trapezoid(s.power, s.omega) / (2 * np.pi) == pytest.approx(
        np.mean(np.abs(z) ** 2), rel=0.05)  # windowed segments weigh samples unevenly
    assert s.omega[np.argmax(s.power)] == pytest.approx(-3.0, abs=0.1)
    w, folded = s.folded()
    assert np.all(w >= 0) and w[np.argmax(folded)] == pytest.approx(3.0, abs=0.1)


def test_in_2d_the_transverse_current_is_j_y_alone():
    j = np.zeros((4, 3, 2), complex)
    j[..., 0], j[..., 1] = 1.0 + 2.0j, 3.0 - 1.0j
    np.testing.assert_array_equal(longitudinal(j), j[..., 0])
    # one transverse direction in 2D: no (j_y + j_z)/2 average, no factor 1/2
    np.testing.assert_array_equal(transverse(j), j[..., 1])
    c = autocorrelation(transverse(j), 1)
    np.testing.assert_allclose(c, np.abs(3.0 - 1.0j) ** 2)


def test_no_sound_speed_without_propagating_peaks():
    from openmm_granular.analysis.modes import Dispersion, sound_speed

    none = Dispersion(np.array([0.1, 0.2]), np.array([0.0, 0.0]), np.ones(2), np.ones(2),
                      np.ones(2), np.array([False, False]), 0.01)
    with pytest.raises(ValueError, match="0 propagating peaks"):
        sound_speed(none)
    from openmm_granular.analysis.modes import half_width_exponent

    with pytest.raises(ValueError, match="0 propagating peaks with resolved widths"):
        half_width_exponent(none)


def test_selecting_wavenumbers_the_stream_holds():
    from openmm_granular.analysis.spectra import select_k

    k = 2 * np.pi * np.arange(1, 5) / 20.0
    j = np.arange(3 * 4 * 2).reshape(3, 4, 2).astype(complex)
    kk, jj = select_k(k, j, [k[2], k[0]])
    np.testing.assert_array_equal(kk, [k[2], k[0]])
    np.testing.assert_array_equal(jj, j[:, [2, 0]])
    with pytest.raises(ValueError, match="k = 0.5/σ is not in the stream"):
        select_k(k, j, 0.5)


def test_spectrum_errors():
    with pytest.raises(ValueError, match="segment=100 reports is longer"):
        power_spectrum(np.zeros(50), 0.1, segment=100)
    with pytest.raises(ValueError, match="dt=0"):
        power_spectrum(np.zeros(50), 0.0)
    with pytest.raises(ValueError, match="holds 0 frequencies"):
        fit_peak(np.linspace(0, 1, 10), np.ones(10), window=(5.0, 6.0))


@pytest.mark.parametrize("orientation", ["layers", pytest.param("rows", marks=pytest.mark.slow)])
def test_compressed_lattice_phonons_match_lattice_dynamics(orientation):
    """Low-energy thermal motion of a compressed lattice: the harmonic dispersion (~15 s).

    δ_0 = 0.01, velocities 2e-5 σ/τ (displacements ~2 % of δ_0: harmonic), 4000 τ of
    currents at the four lowest k along x; measured: within 1.2 % of the nearest-neighbour
    lattice dynamics (stress term included) on both branches and orientations.
    """
    import openmm_granular as g
    from openmm_granular.engine.reports.reporters import CurrentDensityReporter
    from openmm_granular.engine.runfile.writer import MemoryWriter
    from openmm_granular.analysis.modes import dispersion, sound_speed
    from openmm_granular.analysis.theory import lattice_frequencies

    compression = 0.01
    p = g.hexagonal(40 if orientation == "layers" else 36, 8, orientation=orientation,
                    periodic_x=True, compression=compression)
    simulation = g.make_simulation(p, dt=0.05, platform="CPU")
    rng = np.random.default_rng(0)
    v = 2e-5 * rng.standard_normal((p.n, 2))
    g.set_velocities(simulation, v - v.mean(axis=0))
    writer = MemoryWriter()
    reporter = CurrentDensityReporter(writer, 20, p.box[0], 4)  # a report every 1 τ
    reporter.declare()
    writer.start()
    simulation.reporters.append(reporter)
    simulation.step(80_000)
    j = writer.arrays()["currents"]["j"]
    for current, branch in ((longitudinal(j), 0), (transverse(j), 1)):
        measured = dispersion(reporter.k, current, 1.0, segment=j.shape[0] // 2)
        theory = lattice_frequencies(reporter.k, compression=compression,
                                     orientation=orientation)[branch]
        assert measured.propagating.all()
        np.testing.assert_allclose(measured.omega, theory, rtol=0.02)
        if branch == 0:  # the long-wave speed a (9κ + 3t)^{1/2} / √8 from the lowest two k
            c, error = sound_speed(measured, k_max=reporter.k[1])
            assert c == pytest.approx(float(theory[0] / reporter.k[0]), rel=0.02)
            assert error > 0


def test_peak_width_does_not_depend_on_the_spectrum_noise():
    """A Lorentzian (Γ = 0.1) under Welch-like χ² noise of 32 degrees of freedom (16
    segments): the window follows the fitted width, not where the noise first dips below
    half maximum (that walk alone gave Γ = 0.089 ± 0.004, s.d. 0.025)."""
    rng = np.random.default_rng(0)
    w = np.arange(0.0, 3.0, 0.005)
    line = 1.0 / (1.0 + ((w - 1.0) / 0.1) ** 2) + 0.002
    widths = []
    for _ in range(40):
        try:
            peak = fit_peak(w, line * rng.chisquare(32, w.size) / 32, resolution=0.005)
        except ValueError:  # a start so noisy that no fit converges
            continue
        if peak.resolved:  # a noise spike caught instead is flagged (and left out of z)
            widths.append(peak.half_width)
    assert len(widths) >= 37
    assert np.mean(widths) == pytest.approx(0.1, rel=0.02) and np.std(widths) < 0.006


def test_half_width_exponent_says_which_reference_it_favours():
    from openmm_granular.analysis.modes import Dispersion, half_width_exponent

    k = np.linspace(0.1, 1.0, 10)
    rng = np.random.default_rng(2)
    gamma = 0.3 * k**1.5 * np.exp(0.01 * rng.standard_normal(k.size))
    d = Dispersion(k, 2 * k, 0.01 * k, gamma, 0.01 * gamma, np.ones(k.size, bool), 0.001)
    fit, comparison = half_width_exponent(d)
    assert fit.value == pytest.approx(1.5, abs=0.03)
    assert comparison["favoured"] == "KPZ 3/2" and comparison["by"] > 3
    assert abs(comparison["sigmas"]["KPZ 3/2"]) < 3
    # one power law: the halves agree within their noise, the error stays near the fit's
    assert comparison["halves"] == pytest.approx([1.5, 1.5], abs=0.06)
    assert comparison["error"] == pytest.approx(np.hypot(fit.error, comparison["systematic"]))
    assert comparison["systematic"] < 0.05


def test_half_width_exponent_carries_the_fit_range_systematic():
    from openmm_granular.analysis.modes import Dispersion, half_width_exponent

    k = np.linspace(0.1, 1.2, 12)  # Γ ∝ k^1.8 below k = 0.6, k^1.4 above (continuous)
    gamma = np.where(k < 0.6, k**1.8, 0.6**0.4 * k**1.4)
    d = Dispersion(k, 2 * k, 0.01 * k, gamma, 0.001 * gamma, np.ones(k.size, bool), 1e-4)
    fit, comparison = half_width_exponent(d)
    assert comparison["halves"] == pytest.approx([1.8, 1.4], abs=1e-9)
    assert comparison["systematic"] == pytest.approx(0.2, abs=1e-9)
    assert comparison["error"] > 0.2 > 5 * fit.error  # the fit alone (scaled by χ²) says 0.03
    # the 3/2 and 5/3 references are both within 1σ: neither is favoured by much
    assert max(abs(v) for v in comparison["sigmas"].values()) < 1.0
    # fewer than 6 peaks: no halves, the fit's error alone
    few = Dispersion(k[:5], 2 * k[:5], 0.01 * k[:5], gamma[:5], 0.001 * gamma[:5],
                     np.ones(5, bool), 1e-4)
    fit, comparison = half_width_exponent(few)
    assert np.isnan(comparison["systematic"]) and comparison["error"] == fit.error


def _sound_records(rng, k, c, gamma, *, records, n, dt):
    """Records of both directions of a sound mode at each k: ±ck with half-width Γ(k)."""
    out = []
    for _ in range(records):
        out.append(np.column_stack([_oscillator(rng, c * q, g, n, dt)
                                    + _oscillator(rng, -c * q, g, n, dt)
                                    for q, g in zip(k, gamma)])[2000:])
    return out


def test_time_and_frequency_damping_recover_narrow_sound_modes_with_honest_errors():
    from openmm_granular.analysis.damping import damping_in_frequency, damping_in_time

    rng = np.random.default_rng(3)
    k, c, dt = np.array([0.05, 0.2, 0.4]), 0.5, 0.3
    gamma = 0.12 * (k / 1.12) ** 1.5  # Γ(0.05) ≈ 1.1e-3/τ: 1/Γ ≈ 900 τ
    records = _sound_records(rng, k, c, gamma, records=6, n=60000, dt=dt)
    in_time = damping_in_time(k, records, dt)
    assert in_time.method == "time" and in_time.records == 6 and in_time.resolved.all()
    np.testing.assert_allclose(in_time.omega, c * k, rtol=0.02)
    # within four jackknife errors (which are themselves estimates from six records)
    assert np.all(np.abs(in_time.rate - gamma) < 4 * in_time.rate_error)
    assert np.all(in_time.rate_error < 0.25 * gamma)
    coarse = damping_in_frequency(k, records, dt, segment=1024)   # Δω = 0.02/τ
    fine = damping_in_frequency(k, records, dt, segment=16384)    # Δω = 1.3e-3/τ
    # the coarse spectrum cannot tell the slowest mode from ω = 0: no propagating peak
    assert not coarse.resolved[0] and np.isnan(coarse.rate[0])
    assert fine.resolved[1:].all()
    assert np.all(np.abs(fine.rate[1:] - gamma[1:]) < 4 * fine.rate_error[1:])


def test_a_damped_mode_needs_enough_lags_and_a_decay():
    from openmm_granular.analysis.damping import fit_damped_mode, jackknife

    t = 0.5 * np.arange(6)
    with pytest.raises(ValueError, match=">= 8"):
        fit_damped_mode(t, np.cos(t))
    t = 0.5 * np.arange(400)
    with pytest.raises(ValueError, match="holds"):  # a 1/e time of the whole record
        fit_damped_mode(t, np.cos(t) * np.exp(-1e-4 * t), guess=(1.0, 1.0), span=0.1)
    assert np.isnan(jackknife([[1.0], [2.0]], [1.5])).all()  # fewer than 3: no error


def test_damping_takes_one_dt_per_record_and_refuses_a_bad_stretch():
    from openmm_granular.analysis.damping import damping_in_frequency, damping_in_time

    rng = np.random.default_rng(5)
    k, dt = np.array([0.4]), 0.3
    records = _sound_records(rng, k, 0.5, [0.02], records=3, n=12000, dt=dt)
    one = damping_in_time(k, records, dt, longest=300.0)
    each = damping_in_time(k, records, [dt] * 3, longest=300.0)
    np.testing.assert_allclose(each.rate, one.rate, rtol=1e-12)
    # a member whose k is 2 % larger: the stretch puts its peak back on the others'
    faster = _sound_records(rng, 1.02 * k, 0.5, [0.02], records=1, n=12000, dt=dt)
    aligned = damping_in_frequency(k, records + faster, dt, segment=2048,
                                   stretch=[1, 1, 1, 1.02])
    assert abs(aligned.omega[0] - 0.2) < 3 * aligned.omega_error[0] + 0.002
    with pytest.raises(ValueError, match="stretch"):
        damping_in_time(k, records, dt, stretch=[1.0, 1.5, 1.0])
    with pytest.raises(ValueError, match="dt="):
        damping_in_frequency(k, records, [dt, -dt, dt], segment=512)
    with pytest.raises(ValueError, match="longest="):
        damping_in_time(k, records, dt, longest=1e6)
