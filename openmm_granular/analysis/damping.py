"""Sound damping Γ_L(k) over an ensemble of records, in time and in frequency.

A sound mode of wavenumber k that lives 1/Γ is a Lorentzian of half-width Γ in the current
spectrum (:mod:`.modes`), and in time a damped oscillation of the current correlation,

    C(k, t) = Re ⟨j*(k, t_0) j(k, t_0 + t)⟩ ≈ a e^{-Γ t} (cos ω t + b sin ω t)

(both directions of propagation together: the real part is the transform of the folded
spectrum).  The spectrum needs segments many times 1/Γ long to resolve Γ, the correlation
only a record of a few 1/Γ, so at small k, where Γ falls below the spectra's resolution,
the time domain still measures it.

- :func:`fit_damped_mode`: the damped oscillation fitted to one C(t) (scipy curve_fit),
  over t from half a period to ``span``/Γ, the end iterated on the fitted Γ;
- :func:`damping_in_time`: C(k, t) of each record (:func:`~.spectra.autocorrelation`),
  averaged over the records, fitted at every k;
- :func:`damping_in_frequency`: the Welch spectra of each record averaged over the records
  (:func:`~.spectra.mean_spectrum`), a Lorentzian fitted at every k (:func:`~.modes.fit_peak`).

Both give a :class:`Damping` whose errors are jackknife errors over the records (each
record left out in turn: the spread between packings, and the correlations between lags or
frequencies, included), so ensemble members must be independent (packings, not segments
of one run).

Reduced units: k in 1/σ, t in τ, ω and Γ in 1/τ, j in σ/τ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spectra import autocorrelation, mean_spectrum, power_spectrum

__all__ = ["DampedMode", "Damping", "fit_damped_mode", "damping_in_time",
           "damping_in_frequency", "jackknife"]


@dataclass(frozen=True)
class DampedMode:
    """C(t) ≈ a e^{-Γ t} (cos ω t + b sin ω t), fitted.

    All quantities in reduced units (σ = m = K = 1).

    Examples
    --------
    >>> import numpy as np
    >>> from openmm_granular.analysis.damping import fit_damped_mode
    >>> t = np.arange(0.0, 600.0, 0.5)
    >>> mode = fit_damped_mode(t, np.exp(-0.01 * t) * np.cos(0.3 * t))
    >>> round(mode.rate, 6), [round(v, 1) for v in mode.t_range]
    (0.01, [10.5, 300.0])

    Attributes
    ----------
    omega, omega_error : float
        ω and its fit error, in 1/τ.
    rate, rate_error : float
        Γ (the half-width at half maximum of the matching Lorentzian) and its fit error, in
        1/τ.
    amplitude : float
        a, in the units of C.
    phase : float
        b, dimensionless.
    t_range : tuple of float
        The fitted (t_min, t_max), in τ.
    resolved : bool
        Whether the record reached ``span``/Γ (otherwise Γ is fitted to the start of the
        decay only).
    """

    omega: float
    omega_error: float
    rate: float
    rate_error: float
    amplitude: float
    phase: float
    t_range: tuple
    resolved: bool


def _oscillation(t, a, omega, rate, b):
    return a * np.exp(-rate * t) * (np.cos(omega * t) + b * np.sin(omega * t))


def _guess(t, c):
    """ω from the transform of C(t), Γ from where its envelope first falls below 1/e."""
    from scipy.signal import hilbert

    size = 1 << int(np.ceil(np.log2(8 * t.size)))
    power = np.abs(np.fft.rfft(c, n=size))
    freq = 2 * np.pi * np.fft.rfftfreq(size, d=t[1] - t[0])
    omega = float(freq[1 + np.argmax(power[1:])])
    envelope = np.abs(hilbert(c))
    below = np.flatnonzero(envelope < envelope[0] / np.e)
    rate = 1.0 / t[below[0]] if below.size and below[0] > 0 else 1.0 / t[-1]
    return omega, float(rate)


def fit_damped_mode(t, c, *, guess=None, span=3.0, t_min=None):
    """Fit a e^{-Γ t} (cos ω t + b sin ω t) to a correlation C(t).

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    t : array_like, shape (n,)
        Lags from 0, equally spaced, in τ.
    c : array_like, shape (n,)
        C(t), real (e.g. the real part of ⟨j*(k, t_0) j(k, t_0 + t)⟩, in (σ/τ)²).
    guess : tuple of float, optional
        (ω, Γ) to start from, in 1/τ; default from C itself (its transform's peak, its
        envelope's 1/e time).
    span : float
        Dimensionless: the fit ends at ``span``/Γ (iterated on the fitted Γ, at most 6
        times, until Γ changes by less than 1 %), or at the last lag.
    t_min : float, optional
        Start of the fit, in τ (default: half a period π/ω, past the fast decay of what is
        not the mode).

    Returns
    -------
    DampedMode

    Raises
    ------
    ValueError
        If the fit does not converge or the range holds fewer than 8 lags.

    Examples
    --------
    An exactly damped oscillation, ω = 0.5/τ, Γ = 0.02/τ:

    >>> import numpy as np
    >>> from openmm_granular.analysis.damping import fit_damped_mode
    >>> t = 0.5 * np.arange(2000)
    >>> mode = fit_damped_mode(t, 2.0 * np.exp(-0.02 * t) * np.cos(0.5 * t))
    >>> round(mode.omega, 6), round(mode.rate, 6), round(mode.amplitude, 6), mode.resolved
    (0.5, 0.02, 2.0, True)
    """
    from scipy.optimize import curve_fit

    t = np.asarray(t, float)
    c = np.asarray(c, float)
    if t.ndim != 1 or t.shape != c.shape or t.size < 8:
        raise ValueError(f"t and c must be 1D of one length >= 8, got {t.shape}, {c.shape}")
    omega, rate = _guess(t, c) if guess is None else map(float, guess)
    start = np.pi / omega if t_min is None else float(t_min)
    params = (c[0], omega, rate, 0.0)
    for _ in range(6):
        end = min(span / params[2], t[-1])
        use = (t >= start) & (t <= end)
        if use.sum() < 8:
            raise ValueError(f"the fit range [{start:.4g}, {end:.4g}] τ holds {int(use.sum())} "
                             f"lags; need >= 8 (a longer record, or a larger span)")
        try:
            coef, cov = curve_fit(_oscillation, t[use], c[use], p0=params, maxfev=20000)
        except RuntimeError as exc:
            raise ValueError(f"damped-oscillation fit did not converge: {exc}") from None
        if not coef[2] > 0:
            raise ValueError(f"the fitted Γ = {coef[2]:.3g}/τ is not a decay")
        converged = abs(coef[2] - params[2]) < 0.01 * params[2]
        params = tuple(coef)
        if converged:
            break
    err = np.sqrt(np.diag(cov))
    end = min(span / params[2], t[-1])
    return DampedMode(float(params[1]), float(err[1]), float(params[2]), float(err[2]),
                      float(params[0]), float(params[3]), (float(start), float(end)),
                      bool(span / params[2] <= t[-1]))


@dataclass(frozen=True)
class Damping:
    """Frequency and damping rate of the sound mode at every k, over an ensemble.

    All quantities in reduced units (σ = m = K = 1).

    Examples
    --------
    Built by :func:`damping_in_time` or :func:`damping_in_frequency`; by hand:

    >>> import numpy as np
    >>> from openmm_granular.analysis.damping import Damping
    >>> d = Damping(np.array([0.1]), np.array([0.05]), np.array([1e-4]), np.array([2e-3]),
    ...             np.array([2e-4]), np.array([True]), "time", 8, 1e-4)
    >>> d.as_dict()["rate"], d.method
    ([0.002], 'time')

    Attributes
    ----------
    k : ndarray, shape (n_k,)
        In 1/σ.
    omega, omega_error : ndarray, shape (n_k,)
        ω(k) of the ensemble's mean and its jackknife error, in 1/τ (NaN: no fit).
    rate, rate_error : ndarray, shape (n_k,)
        Γ(k) (half-width at half maximum) and its jackknife error, in 1/τ.
    resolved : ndarray of bool, shape (n_k,)
        In time: the record reached ``span``/Γ; in frequency: Γ above the resolution.
    method : str
        ``"time"`` or ``"frequency"``.
    records : int
        Number of ensemble members (records) used.
    resolution : float
        The time domain: 1/(longest lag), in 1/τ; the frequency domain: Δω, in 1/τ.
    """

    k: np.ndarray
    omega: np.ndarray
    omega_error: np.ndarray
    rate: np.ndarray
    rate_error: np.ndarray
    resolved: np.ndarray
    method: str
    records: int
    resolution: float

    def as_dict(self):
        """Plain numbers and lists (for JSON and tables)."""
        return {name: (v.tolist() if isinstance(v, np.ndarray) else v)
                for name, v in ((n, getattr(self, n)) for n in self.__dataclass_fields__)}


def jackknife(values, full):
    """The jackknife error of an estimate from its leave-one-out values.

    Parameters
    ----------
    values : array_like, shape (M, ...)
        The estimate with each of the M members left out (NaN: that fit failed, left
        out), in any units (the result is in the units of ``values``).
    full : array_like, shape (...)
        The estimate from all members, in the units of ``values`` (its shape is the
        result's).

    Returns
    -------
    ndarray, shape (...)
        √((M − 1)/M Σ (θ_i − θ̄)²), in the units of ``values``; NaN where fewer than 3
        leave-one-out values exist.

    Examples
    --------
    For a mean, the jackknife error is the standard error s/√m:

    >>> import numpy as np
    >>> from openmm_granular.analysis.damping import jackknife
    >>> x = np.array([1.0, 2.0, 4.0, 7.0])
    >>> loo = np.array([np.delete(x, i).mean() for i in range(4)])
    >>> bool(np.isclose(jackknife(loo, x.mean()), x.std(ddof=1) / 2))
    True
    """
    v = np.asarray(values, float)
    shape = np.shape(full)
    m = np.sum(np.isfinite(v), axis=0)
    if v.shape[1:] != shape:
        raise ValueError(f"values must have shape (m, *{shape}), got {v.shape}")
    error = np.full(shape, np.nan)
    enough = m >= 3
    if np.any(enough):
        part = v[:, enough] if shape else v
        mean = np.nanmean(part, axis=0)
        spread = (m[enough] - 1) / m[enough] * np.nansum((part - mean) ** 2, axis=0)
        error[enough] = np.sqrt(spread)
    return error


def _stretch(stretch, n):
    factors = np.ones(n) if stretch is None else np.asarray(stretch, float)
    if factors.shape != (n,) or not np.all(np.abs(factors - 1) < 0.1):
        raise ValueError(f"stretch must hold one factor within 10 % of 1 per record ({n}), "
                         f"got {stretch!r}")
    return factors


def _steps(dt, n):
    steps = np.broadcast_to(np.asarray(dt, float), (n,))
    if not np.all(np.isfinite(steps) & (steps > 0)):
        raise ValueError(f"dt={dt!r} must be the time between reports, > 0 (in τ)")
    return steps


def _records(records):
    records = [np.asarray(r) for r in records]
    if not records:
        raise ValueError("no records")
    if any(r.ndim != 2 or r.shape[1] != records[0].shape[1] for r in records):
        raise ValueError("every record must have shape (n_t, n_k) with one n_k")
    return records


def _fit_columns(t, c, k_size, *, span, guesses):
    """fit_damped_mode at every column of c; (ω, ω error, Γ, Γ error) rows and resolved."""
    out = np.full((4, k_size), np.nan)
    resolved = np.zeros(k_size, bool)
    for i in range(k_size):
        guess = None if guesses is None or not np.all(np.isfinite(guesses[i])) else guesses[i]
        try:
            mode = fit_damped_mode(t, c[:, i], span=span, guess=guess)
        except ValueError:
            continue
        out[:, i] = mode.omega, mode.omega_error, mode.rate, mode.rate_error
        resolved[i] = mode.resolved
    return out, resolved


def damping_in_time(k, records, dt, *, longest=None, span=3.0, stretch=None):
    """Γ(k) and ω(k) from damped oscillations fitted to the mean current correlation.

    All quantities in reduced units (σ = m = K = 1).

    Each record's C(k, t) (:func:`~.spectra.autocorrelation`, real part) is put on one grid
    of lags and averaged over the records.  Packings differ a little in L_x, so the same n
    is a slightly different k, and ω, in each; averaged as they are, the oscillations
    would dephase and the mean decay faster than any member.  ``stretch`` (f_i = k_i/k̄ of
    each record, known exactly) puts every member on the mean's phase, C_i(t/f_i), at the
    cost of changing its Γ by the same small factor.  What it cannot remove is the spread
    of the sound speed between packings (their c_L differ by ≈ 0.3 %), a dephasing
    e^{-(δω t)²/2} that matters only where t reaches 1/δω (≈ 10⁴ τ at k = 0.05/σ).

    Parameters
    ----------
    k : array_like, shape (n_k,)
        In 1/σ (e.g. the records' mean).
    records : sequence of array_like, shape (n_t, n_k)
        j_l(k, t) of each independent record (packing), reports dt apart, in σ/τ.
    dt : float or sequence of float
        Time between reports, in τ: one for all records, or one per record.
    longest : float, optional
        Longest lag, in τ (default: a quarter of the shortest record).
    span : float
        Dimensionless: the fit ends at ``span``/Γ (:func:`fit_damped_mode`).
    stretch : sequence of float, optional
        One factor f_i per record (dimensionless, near 1; e.g. k_i/k̄): C_i(t/f_i) is
        averaged (see above); default none.

    Returns
    -------
    Damping
        Errors: jackknife over the records.

    Examples
    --------
    Three records of a sound mode at k = 0.4/σ, ω = 0.2/τ, Γ = 0.02/τ (both directions,
    driven by seeded noise):

    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> from openmm_granular.analysis.damping import damping_in_time
    >>> rng = np.random.default_rng(0)
    >>> def mode(w):
    ...     noise = rng.normal(size=20000) + 1j * rng.normal(size=20000)
    ...     return lfilter([1.0], [1.0, -np.exp((1j * w - 0.02) * 0.3)], noise)
    >>> records = [(mode(0.2) + mode(-0.2))[:, None] for _ in range(3)]
    >>> d = damping_in_time([0.4], records, 0.3)
    >>> bool(abs(d.omega[0] - 0.2) < 0.01), bool(abs(d.rate[0] / 0.02 - 1) < 0.3), d.records
    (True, True, 3)
    """
    k = np.asarray(k, float)
    records = _records(records)
    n = len(records)
    steps = _steps(dt, n)
    record_time = min(r.shape[0] * h for r, h in zip(records, steps))
    longest = record_time / 4 if longest is None else float(longest)
    if not 0 < longest < record_time:
        raise ValueError(f"longest={longest!r} must be in (0, {record_time:.4g}) τ, the "
                         f"shortest record")
    t = np.arange(0.0, longest, float(np.mean(steps)))
    # each record's correlation a little beyond the grid, for the stretch
    own = [(h * np.arange(m + 1), autocorrelation(r, max_lag=m).real)
           for r, h in zip(records, steps)
           for m in [min(int(np.ceil(1.05 * longest / h)), r.shape[0] - 1)]]
    factors = _stretch(stretch, n)
    c = np.array([np.column_stack([np.interp(t / f, lag, cq, right=np.nan) for cq in ci.T])
                  for (lag, ci), f in zip(own, factors)])
    full, resolved = _fit_columns(t, np.nanmean(c, axis=0), k.size, span=span, guesses=None)
    guesses = list(zip(full[0], full[2]))  # each leave-one-out fit starts from the full one
    if n >= 3:
        loo = np.array([_fit_columns(t, np.nanmean(np.delete(c, j, axis=0), axis=0), k.size,
                                     span=span, guesses=guesses)[0] for j in range(n)])
        errors = [jackknife(loo[:, q], full[q]) for q in (0, 2)]
    else:
        errors = [full[1], full[3]]
    return Damping(k, full[0], errors[0], full[2], errors[1], resolved, "time", n,
                   1.0 / t[-1])


def damping_in_frequency(k, records, dt, *, segment, window="hann", stretch=None):
    """Γ(k) and ω(k) from Lorentzians fitted to the mean Welch spectrum of the records.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    k : array_like, shape (n_k,)
        In 1/σ.
    records : sequence of array_like, shape (n_t, n_k)
        j_l(k, t) of each independent record (packing), in σ/τ.
    dt : float or sequence of float
        Time between reports, in τ: one for all, or one per record (the spectra are then
        resampled onto the grid of the mean dt, linearly between frequencies).
    segment : int
        Reports per Welch segment (Δω = 2π/(segment dt)).
    window : str
        The Welch window.
    stretch : sequence of float, optional
        One dimensionless factor f_i per record, as :func:`damping_in_time`'s: P_i(ω f_i)
        is averaged.

    Returns
    -------
    Damping
        Errors: jackknife over the records; ``resolved``: Γ above Δω.

    Examples
    --------
    The same three records as :func:`damping_in_time`'s example, in Welch segments of
    2048 reports (Δω = 0.01/τ, finer than Γ = 0.02/τ):

    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> from openmm_granular.analysis.damping import damping_in_frequency
    >>> rng = np.random.default_rng(0)
    >>> def mode(w):
    ...     noise = rng.normal(size=20000) + 1j * rng.normal(size=20000)
    ...     return lfilter([1.0], [1.0, -np.exp((1j * w - 0.02) * 0.3)], noise)
    >>> records = [(mode(0.2) + mode(-0.2))[:, None] for _ in range(3)]
    >>> d = damping_in_frequency([0.4], records, 0.3, segment=2048)
    >>> bool(abs(d.rate[0] / 0.02 - 1) < 0.3), bool(d.resolved[0]), d.method
    (True, True, 'frequency')
    """
    from .modes import spectrum_dispersion
    from .spectra import Spectrum

    records = _records(records)
    n = len(records)
    steps, factors = _steps(dt, n), _stretch(stretch, n)
    spectra = [power_spectrum(r, h, segment=segment, window=window)
               for r, h in zip(records, steps)]
    grid = power_spectrum(records[0][:segment], float(np.mean(steps)), segment=segment,
                          window=window)
    spectra = [s if np.array_equal(s.omega, grid.omega) and f == 1 else
               Spectrum(grid.omega, np.column_stack([np.interp(grid.omega * f, s.omega, p)
                                                     for p in s.power.T]),
                        grid.resolution, s.segments, s.window)
               for s, f in zip(spectra, factors)]
    full = spectrum_dispersion(k, mean_spectrum(spectra))
    if n >= 3:
        loo = [spectrum_dispersion(k, mean_spectrum(spectra[:j] + spectra[j + 1:]))
               for j in range(n)]
        omega_error = jackknife([d.omega for d in loo], full.omega)
        rate_error = jackknife([d.half_width for d in loo], full.half_width)
    else:
        omega_error, rate_error = full.omega_error, full.half_width_error
    ok = full.propagating & np.isfinite(full.half_width)
    return Damping(full.k, np.where(ok, full.omega, np.nan), omega_error,
                   np.where(ok, full.half_width, np.nan), rate_error,
                   ok & full.resolved, "frequency", n, full.resolution)
