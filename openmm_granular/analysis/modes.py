"""The modes of a fluctuating state: spectral peaks, dispersion, sound, half-widths (Fig. 3).

From the power spectra of :mod:`.spectra`:

- :func:`fit_peak`: a Lorentzian A/(1 + ((ω - ω_0)/Γ)²) + B around the peak, ω_0 and the
  half-width at half maximum Γ (the inverse lifetime) with uncertainties (scipy curve_fit,
  least squares in log P, where the estimate's noise is the same at the peak and in the
  wings);
- :func:`dispersion`: the peak of every wavenumber, and which ones propagate;
- :func:`sound_speed`: c from the low-k slope of ω(k);
- :func:`half_width_exponent`: Γ ∝ k^z, with its fit-range systematic, beside the
  references (:data:`HALF_WIDTH_EXPONENTS`).

Reduced units: k in 1/σ, t in τ, ω in 1/τ, j in σ/τ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spectra import power_spectrum

__all__ = ["Peak", "fit_peak", "Dispersion", "dispersion", "spectrum_dispersion", "sound_speed",
           "half_width_exponent", "HALF_WIDTH_EXPONENTS"]


@dataclass(frozen=True)
class Peak:
    """A Lorentzian peak A/(1 + ((ω - ω_0)/Γ)²) + B.

    All quantities in reduced units (σ = m = K = 1).

    Attributes
    ----------
    omega : float
        ω_0, in 1/τ.
    omega_error : float
        Its uncertainty, in 1/τ.
    half_width : float
        Γ, the half-width at half maximum (inverse lifetime), in 1/τ.
    half_width_error : float
        Its uncertainty, in 1/τ.
    height : float
        A, in the units of the spectrum P(ω).
    background : float
        B, in the units of the spectrum P(ω).
    resolved : bool
        Whether Γ exceeds the spectrum's resolution (otherwise Γ is an upper bound).

    Examples
    --------
    A Lorentzian of Γ = 0.2/τ fitted by :func:`fit_peak`, on a spectrum resolved to
    Δω = 0.5/τ (too coarse for it):

    >>> import numpy as np
    >>> from openmm_granular.analysis.modes import fit_peak
    >>> omega = np.linspace(0.01, 10.0, 1000)
    >>> power = 1.0 / (1.0 + ((omega - 3.0) / 0.2) ** 2) + 0.01
    >>> peak = fit_peak(omega, power, resolution=0.5)
    >>> round(peak.half_width, 4), peak.resolved
    (0.2, False)
    """

    omega: float
    omega_error: float
    half_width: float
    half_width_error: float
    height: float
    background: float
    resolved: bool


def _lorentzian(w, a, w0, gamma, b):
    return a / (1.0 + ((w - w0) / gamma) ** 2) + b


def fit_peak(omega, power, *, window=None, resolution=None):
    """Fit a Lorentzian to the highest peak of P(ω) (at ω > 0 unless told otherwise).

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    omega : array_like, shape (n,)
        Frequencies, in 1/τ (e.g. :meth:`Spectrum.folded`).
    power : array_like, shape (n,)
        P(ω) there, e.g. of the currents, in (σ/τ)² τ.
    window : tuple of float, optional
        (ω_min, ω_max) to search and fit in.  Default: around the highest point at ω > 0
        (a peak at ω = 0 is a diffusive, non-propagating mode, which this function does
        not fit), first ±6 of the half-widths found by walking down to half maximum, then
        ω_0 ± 6 Γ of the fit itself (at least ±5 bins), refitted until Γ changes by less
        than 1 % (at most 5 times).  The walk alone depends on the spectrum's noise (a
        Welch estimate with fewer segments stops earlier), and the fitted width on the
        window, since measured lines are not exactly Lorentzian.
    resolution : float, optional
        Δω of the spectrum, in 1/τ, to flag unresolved peaks.

    Returns
    -------
    Peak

    Raises
    ------
    ValueError
        If the range is empty or the fit does not converge.

    Examples
    --------
    A Lorentzian of height 1 at ω_0 = 3/τ, half-width Γ = 0.2/τ, on a background of 0.01:

    >>> import numpy as np
    >>> from openmm_granular.analysis.modes import fit_peak
    >>> omega = np.linspace(0.01, 10.0, 1000)
    >>> power = 1.0 / (1.0 + ((omega - 3.0) / 0.2) ** 2) + 0.01
    >>> peak = fit_peak(omega, power)
    >>> round(peak.omega, 4), round(peak.half_width, 4)
    (3.0, 0.2)
    >>> round(peak.height, 4), round(peak.background, 4), peak.resolved
    (1.0, 0.01, True)
    """
    peak = _fit_peak(omega, power, window=window, resolution=resolution)
    if window is not None:
        return peak
    w = np.asarray(omega, float)
    step = float(np.min(np.diff(w)))
    for _ in range(5):  # the window from the fitted width, not from the noisy walk
        half = max(6.0 * peak.half_width, 5.0 * step)
        try:
            again = _fit_peak(w, power, window=(max(peak.omega - half, np.nextafter(0, 1)),
                                                peak.omega + half), resolution=resolution)
        except ValueError:  # too few points left: keep the walk's fit
            break
        converged = abs(again.half_width - peak.half_width) < 0.01 * peak.half_width
        peak = again
        if converged:
            break
    return peak


def _fit_peak(omega, power, *, window, resolution):
    """One Lorentzian fit (:func:`fit_peak` without the window iteration)."""
    from scipy.optimize import curve_fit

    w = np.asarray(omega, float)
    p = np.asarray(power, float)
    lo, hi = (np.nextafter(0, 1), np.inf) if window is None else window
    keep = (w >= lo) & (w <= hi) & np.isfinite(p)
    if keep.sum() < 5:
        raise ValueError(f"window={window!r} holds {int(keep.sum())} frequencies; a peak fit "
                         f"needs >= 5")
    w, p = w[keep], p[keep]
    if window is None:  # narrow to the highest peak: the far wings would dominate log P
        top = int(np.argmax(p))
        lo_i = hi_i = top
        while lo_i > 0 and p[lo_i] > p[top] / 2:
            lo_i -= 1
        while hi_i < p.size - 1 and p[hi_i] > p[top] / 2:
            hi_i += 1
        reach = max(6 * (hi_i - lo_i) // 2, 5)
        near = slice(max(0, top - reach), min(p.size, top + reach + 1))
        w, p = w[near], p[near]
        if w.size < 5:
            raise ValueError("the highest peak sits at the edge of the spectrum; give window")
    k = int(np.argmax(p))
    half = p[k] / 2
    above = np.flatnonzero(p > half)
    guess_gamma = max(0.5 * (w[above].max() - w[above].min()), np.min(np.diff(w)))
    p0 = (p[k] - np.min(p), w[k], guess_gamma, max(np.min(p), 1e-12 * p[k]))
    if np.any(p <= 0):
        raise ValueError("power must be > 0 in the fit window (the fit is made in log P)")

    def log_model(v, a, w0, gamma, b):
        return np.log(_lorentzian(v, a, w0, gamma, b))

    try:
        # in log P: a Welch estimate's noise is multiplicative (χ² with 2 × segments
        # degrees of freedom), so equal weights in log P weigh the peak and the wings alike
        coef, cov = curve_fit(log_model, w, np.log(p), p0=p0, maxfev=20000,
                              bounds=([0, w.min(), 1e-12, 0], [np.inf, w.max(), np.inf,
                                                               np.inf]))
    except RuntimeError as exc:
        raise ValueError(f"Lorentzian fit did not converge in {window!r}: {exc}") from None
    err = np.sqrt(np.diag(cov))
    resolved = True if resolution is None else bool(coef[2] > resolution)
    return Peak(float(coef[1]), float(err[1]), float(abs(coef[2])), float(err[2]),
                float(coef[0]), float(coef[3]), resolved)


@dataclass(frozen=True)
class Dispersion:
    """Peak frequency and half-width of P(k, ω) at each k.

    All quantities in reduced units (σ = m = K = 1).

    Attributes
    ----------
    k : ndarray, shape (n_k,)
        In 1/σ.
    omega, omega_error : ndarray, shape (n_k,)
        Peak frequency ω_0(k) and its uncertainty, in 1/τ (NaN where no peak was fitted).
    half_width, half_width_error : ndarray, shape (n_k,)
        Γ(k), in 1/τ.
    propagating : ndarray of bool, shape (n_k,)
        A propagating mode: a peak at ω_0 > 2 Δω, narrower than its frequency
        (ω_0 > 2Γ), standing above the spectrum at ω = 0 (P(0) < P(ω_0)/2: a sound
        mode's current spectrum vanishes at ω = 0, a diffusive mode's peaks there).
    resolved : ndarray of bool, shape (n_k,)
        Γ larger than the resolution Δω (otherwise Γ is an upper bound).
    resolution : float
        Δω of the spectra, in 1/τ.

    Examples
    --------
    Built by hand: a linear, propagating branch ω = 1.5 k (as :func:`dispersion` returns):

    >>> import numpy as np
    >>> from openmm_granular.analysis.modes import Dispersion, sound_speed
    >>> k = np.array([0.2, 0.4, 0.6, 0.8])
    >>> result = Dispersion(k, 1.5 * k, np.full(4, 0.01), 0.1 * k, np.full(4, 0.001),
    ...                     np.ones(4, bool), 0.001)
    >>> round(sound_speed(result)[0], 4), result.resolved is None
    (1.5, True)
    """

    k: np.ndarray
    omega: np.ndarray
    omega_error: np.ndarray
    half_width: np.ndarray
    half_width_error: np.ndarray
    propagating: np.ndarray
    resolution: float
    resolved: np.ndarray | None = None


def dispersion(k, series, dt, *, segment=None, window="hann"):
    """Fit the peak of the folded spectrum (ω ≥ 0, both directions) at every k.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    k : array_like, shape (n_k,)
        Wavenumbers, in 1/σ.
    series : array_like, shape (n_t, n_k)
        j_l or j_t against time, in σ/τ (e.g. :func:`longitudinal` of the ``currents`` stream).
    dt : float
        Time between reports, in τ.
    segment : int, optional
        Reports per Welch segment (see :func:`power_spectrum`).
    window : str
        The Welch window.

    Returns
    -------
    Dispersion

    Examples
    --------
    Damped modes exp((i c k − Γ) t) driven by white noise (seeded), c = 1.5 σ/τ and
    Γ = 0.2/τ: the peaks fall at ω_0 = c k with half-width Γ:

    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> from openmm_granular.analysis.modes import dispersion
    >>> rng = np.random.default_rng(0)
    >>> k, dt = np.array([0.5, 1.0, 1.5]), 0.1
    >>> z = np.exp((1.5j * k - 0.2) * dt)
    >>> noise = rng.normal(size=(8192, 3)) + 1j * rng.normal(size=(8192, 3))
    >>> x = np.column_stack([lfilter([1.0], [1.0, -z[i]], noise[:, i]) for i in range(3)])
    >>> result = dispersion(k, x, dt, segment=512)
    >>> bool(np.allclose(result.omega, 1.5 * k, atol=0.05))
    True
    >>> bool(np.allclose(result.half_width, 0.2, atol=0.03))
    True
    >>> result.propagating.tolist(), result.resolved.tolist()
    ([True, True, True], [True, True, True])
    """
    k = np.asarray(k, float)
    x = np.asarray(series)
    if x.ndim != 2 or x.shape[1] != k.size:
        raise ValueError(f"series must have shape (n_t, {k.size}) for {k.size} wavenumbers, "
                         f"got {x.shape}")
    return spectrum_dispersion(k, power_spectrum(x, dt, segment=segment, window=window))


def spectrum_dispersion(k, spectrum):
    """:func:`dispersion` of a spectrum already estimated (e.g. averaged over packings).

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    k : array_like, shape (n_k,)
        Wavenumbers, in 1/σ.
    spectrum : Spectrum
        P(k, ω) with one column per k (:func:`~openmm_granular.analysis.spectra.power_spectrum`,
        :func:`~openmm_granular.analysis.spectra.mean_spectrum`).

    Returns
    -------
    Dispersion

    Examples
    --------
    Two records' spectra averaged, then their peak (c = 1.5 σ/τ, Γ = 0.2/τ):

    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> from openmm_granular.analysis.modes import spectrum_dispersion
    >>> from openmm_granular.analysis.spectra import mean_spectrum, power_spectrum
    >>> rng = np.random.default_rng(0)
    >>> z = np.exp((1.5j - 0.2) * 0.1)
    >>> def record():
    ...     noise = rng.normal(size=(8192, 1)) + 1j * rng.normal(size=(8192, 1))
    ...     return lfilter([1.0], [1.0, -z], noise, axis=0)
    >>> spectrum = mean_spectrum([power_spectrum(record(), 0.1, segment=512) for _ in range(2)])
    >>> result = spectrum_dispersion([1.0], spectrum)
    >>> bool(abs(result.omega[0] - 1.5) < 0.05), bool(abs(result.half_width[0] - 0.2) < 0.03)
    (True, True)
    """
    k = np.asarray(k, float)
    w, p = spectrum.folded()
    if p.ndim != 2 or p.shape[1] != k.size:
        raise ValueError(f"the spectrum must have one column per k ({k.size}), got {p.shape}")
    out = {name: np.full(k.size, np.nan) for name in ("omega", "omega_error", "half_width",
                                                      "half_width_error")}
    propagating = np.zeros(k.size, bool)
    resolved = np.zeros(k.size, bool)
    for i in range(k.size):
        try:
            peak = fit_peak(w, p[:, i], resolution=spectrum.resolution)
        except ValueError:
            continue
        out["omega"][i], out["omega_error"][i] = peak.omega, peak.omega_error
        out["half_width"][i], out["half_width_error"][i] = peak.half_width, peak.half_width_error
        at_peak = np.interp(peak.omega, w, p[:, i])
        propagating[i] = (peak.omega > max(2 * peak.half_width, 2 * spectrum.resolution)
                          and p[0, i] < 0.5 * at_peak)
        resolved[i] = peak.resolved
    return Dispersion(k, out["omega"], out["omega_error"], out["half_width"],
                      out["half_width_error"], propagating, spectrum.resolution, resolved)


def sound_speed(result, *, k_max=None, min_points=2):
    """Slope c of ω = c k through the origin over the propagating peaks with k ≤ k_max.

    Weighted least squares (weights 1/σ_ω²); the uncertainty is the larger of the
    weighted one and the scatter-based one (so a poor straight line is not hidden by
    small per-peak errors).  All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    result : Dispersion
    k_max : float, optional
        The end of the linear regime, in 1/σ (default: all k).
    min_points : int
        Smallest number of propagating peaks needed.

    Returns
    -------
    c, error : float
        In σ/τ.

    Raises
    ------
    ValueError
        If fewer than ``min_points`` propagating peaks lie below k_max: there is no
        sound to measure (e.g. the transverse modes of the fluctuating state).

    Examples
    --------
    A linear dispersion ω = 1.5 k gives c = 1.5 σ/τ:

    >>> import numpy as np
    >>> from openmm_granular.analysis.modes import Dispersion, sound_speed
    >>> k = np.array([0.2, 0.4, 0.6, 0.8])
    >>> result = Dispersion(k, 1.5 * k, np.full(4, 0.01), 0.1 * k, np.full(4, 0.001),
    ...                     np.ones(4, bool), 0.001)
    >>> c, error = sound_speed(result)
    >>> round(c, 4), error < 0.02
    (1.5, True)
    >>> round(sound_speed(result, k_max=0.5)[0], 4)
    1.5
    """
    k_max = np.inf if k_max is None else k_max
    use = result.propagating & (result.k <= k_max) & np.isfinite(result.omega)
    if use.sum() < min_points:
        raise ValueError(f"{int(use.sum())} propagating peaks at k <= {k_max:g}/σ; no sound "
                         f"speed without at least {min_points}")
    k, w = result.k[use], result.omega[use]
    sigma = np.where(result.omega_error[use] > 0, result.omega_error[use], np.nan)
    weights = 1.0 / np.nan_to_num(sigma, nan=np.nanmax(sigma) if np.isfinite(sigma).any()
                                  else 1.0) ** 2
    c = float(np.sum(weights * k * w) / np.sum(weights * k * k))
    weighted = float(1.0 / np.sqrt(np.sum(weights * k * k)))
    if k.size > 1:
        s2 = np.sum(weights * (w - c * k) ** 2) / (k.size - 1)
        scatter = float(np.sqrt(s2 / np.sum(weights * k * k)))
    else:
        scatter = 0.0
    return c, max(weighted, scatter)


#: Half-width exponents Γ ∝ k^z to compare with: 1D mode coupling (the paper's 5/3) and
#: nonlinear fluctuating hydrodynamics, KPZ class (van Beijeren 2012; Spohn 2014: 3/2).
HALF_WIDTH_EXPONENTS = {"mode coupling 5/3": 5.0 / 3.0, "KPZ 3/2": 1.5}


def half_width_exponent(result, *, k_range=None):
    """Fit Γ(k) ∝ k^z over the propagating peaks and say which reference exponent it favours.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    result : Dispersion
    k_range : tuple of float, optional
        Inclusive (k_min, k_max) in 1/σ; default all propagating peaks.

    Returns
    -------
    fit : Fit
        ``kind="growth"``, ``value`` z with its error.
    comparison : dict
        ``"halves"``: z fitted to the lower and to the upper half of the peaks used (NaN
        with fewer than 6), ``"systematic"``: half their difference, the fit-range
        systematic (Γ(k) need not be one power law; for one it is of the order of the
        halves' statistical errors: conservative), ``"error"``: the fit's error and the
        systematic in quadrature (the fit's alone with fewer than 6 peaks).  For each of
        :data:`HALF_WIDTH_EXPONENTS`: the distance (z - z_ref)/error in standard
        deviations (``"sigmas"``); ``"favoured"``: the reference closer to z, ``"by"``:
        the ratio of the two distances (how many times closer).

    Examples
    --------
    Half-widths Γ = 0.1 k^{5/3} with 1 % errors favour mode coupling over KPZ:

    >>> import numpy as np
    >>> from openmm_granular.analysis.modes import Dispersion, half_width_exponent
    >>> k = np.linspace(0.1, 1.0, 10)
    >>> gamma = 0.1 * k ** (5 / 3)
    >>> result = Dispersion(k, 1.5 * k, np.full(10, 0.01), gamma, 0.01 * gamma,
    ...                     np.ones(10, bool), 1e-4, np.ones(10, bool))
    >>> fit, comparison = half_width_exponent(result)
    >>> round(fit.value, 4), comparison["favoured"]
    (1.6667, 'mode coupling 5/3')
    >>> [round(z, 4) for z in comparison["halves"]]
    [1.6667, 1.6667]
    """
    from .fits import fit_power_law, usable_errors

    use = result.propagating & np.isfinite(result.half_width) & (result.half_width > 0)
    if result.resolved is not None:  # an unresolved width is only an upper bound
        use &= result.resolved
    if use.sum() < 3:
        raise ValueError(f"{int(use.sum())} propagating peaks with resolved widths; a "
                         f"half-width exponent needs >= 3 (no propagating mode: no Γ(k) law)")
    errors = usable_errors(result.half_width_error[use])
    k, gamma = result.k[use], result.half_width[use]
    fit = fit_power_law(k, gamma, x_range=k_range, growth=True, y_error=errors)
    lo, hi = fit.x_range
    inside = np.flatnonzero((k >= lo) & (k <= hi))
    halves = (np.nan, np.nan)
    if inside.size >= 6:
        parts = np.array_split(inside, 2)
        halves = tuple(fit_power_law(k[j], gamma[j], growth=True,
                                     y_error=None if errors is None else errors[j]).value
                       for j in parts)
    systematic = abs(halves[1] - halves[0]) / 2 if np.all(np.isfinite(halves)) else np.nan
    error = float(np.hypot(fit.error, systematic)) if np.isfinite(systematic) else fit.error
    distance = {name: (fit.value - z) / error if error > 0 else np.inf
                for name, z in HALF_WIDTH_EXPONENTS.items()}
    ordered = sorted(distance, key=lambda name: abs(distance[name]))
    closer, farther = ordered
    comparison = dict(sigmas=distance, favoured=closer,
                      by=abs(distance[farther]) / max(abs(distance[closer]), 1e-300),
                      halves=[float(h) for h in halves], systematic=float(systematic),
                      error=error)
    return fit, comparison
