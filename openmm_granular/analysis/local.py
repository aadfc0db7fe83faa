"""Local exponents: the slope of a log-log curve over sliding windows of x.

One power law fitted over a whole range hides whether the exponent drifts: the decay
exponent r of the amplitude A ∝ n^{-r} may still be growing far from the impact, and the
half-width exponent z of Γ_L ∝ k^z may change from one decade of k to the next.
:func:`local_exponents` fits the same law (:func:`~openmm_granular.analysis.fits.fit_power_law`)
in windows of constant width in log x (``width``: x_max/x_min of a window), stepped by
``step`` (default √width: each window overlaps half of the next), so neighbouring values
are not independent; every other one is.  :func:`ensemble_local_exponents` does it for
every member of an ensemble (seeds, packings) and gives the mean with its standard error
over members beside the fit error of the mean curve.

Units are those of the inputs; the exponents are dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fits import fit_power_law

__all__ = ["LocalExponents", "local_exponents", "ensemble_local_exponents", "windows"]


@dataclass(frozen=True)
class LocalExponents:
    """Exponents fitted in windows of x.

    Examples
    --------
    From :func:`local_exponents`:

    >>> import numpy as np
    >>> from openmm_granular.analysis.local import local_exponents
    >>> n = np.arange(10.0, 100.0)
    >>> local = local_exponents(n, n ** -0.5, width=3.0, step=3.0)
    >>> local.value.round(3).tolist(), local.x_range.tolist()
    ([0.5, 0.5], [[10.0, 30.0], [30.0, 90.0]])

    Attributes
    ----------
    centre : ndarray, shape (m,)
        The geometric centre √(x_min x_max) of each window, in the units of x.
    value : ndarray, shape (m,)
        The exponent in each window (dimensionless): r of y ∝ x^{-r}, or β of y ∝ x^{β}
        with ``growth``.
    error : ndarray, shape (m,)
        Its fit error (dimensionless; for an ensemble, the larger of the mean curve's fit
        error and the standard error over members).
    x_range : ndarray, shape (m, 2)
        Each window's (x_min, x_max), in the units of x.
    n_points : ndarray, shape (m,)
        Number of points in each window.
    spread : ndarray, shape (m,)
        The standard error over the ensemble's members (dimensionless; NaN for one curve).
    members : ndarray, shape (n_members, m)
        Each member's exponent in each window (dimensionless; empty for one curve).
    """

    centre: np.ndarray
    value: np.ndarray
    error: np.ndarray
    x_range: np.ndarray
    n_points: np.ndarray
    spread: np.ndarray
    members: np.ndarray

    def as_dict(self):
        """Plain lists (for JSON summaries and tables)."""
        return {name: np.asarray(getattr(self, name)).tolist()
                for name in self.__dataclass_fields__}


def windows(x_min, x_max, *, width=2.0, step=None):
    """The (lo, hi) windows of constant width in log x that fit between x_min and x_max.

    Parameters
    ----------
    x_min, x_max : float
        The range, in the units of x (0 < x_min < x_max).
    width : float
        hi/lo of every window (> 1, dimensionless).
    step : float, optional
        Ratio of successive windows' lower ends (> 1, dimensionless; default √width).

    Returns
    -------
    ndarray, shape (m, 2)
        The windows' (lo, hi), in the units of x.

    Examples
    --------
    >>> from openmm_granular.analysis.local import windows
    >>> windows(10.0, 80.0, width=2.0, step=2.0).tolist()
    [[10.0, 20.0], [20.0, 40.0], [40.0, 80.0]]
    """
    if not (np.isfinite(x_min) and np.isfinite(x_max) and 0 < x_min < x_max):
        raise ValueError(f"the range ({x_min!r}, {x_max!r}) must have 0 < x_min < x_max")
    if not width > 1:
        raise ValueError(f"width={width!r} must be > 1 (x_max / x_min of a window)")
    step = np.sqrt(width) if step is None else float(step)
    if not step > 1:
        raise ValueError(f"step={step!r} must be > 1 (the ratio of successive windows)")
    count = int(np.floor(np.log(x_max / (x_min * width)) / np.log(step) + 1e-9)) + 1
    lo = x_min * step ** np.arange(max(count, 0))
    return np.column_stack([lo, lo * width])


def _fit_windows(x, y, spans, *, growth, y_error, min_points):
    value = np.full(len(spans), np.nan)
    error = np.full(len(spans), np.nan)
    points = np.zeros(len(spans), int)
    for i, (lo, hi) in enumerate(spans):
        inside = (x >= lo) & (x <= hi) & np.isfinite(y) & (y > 0)
        if inside.sum() < min_points:
            continue
        fit = fit_power_law(x[inside], y[inside], growth=growth,
                            y_error=None if y_error is None else y_error[inside])
        value[i], error[i], points[i] = fit.value, fit.error, fit.n_points
    return value, error, points


def local_exponents(x, y, *, width=2.0, step=None, x_range=None, growth=False, y_error=None,
                    min_points=4):
    """The exponent of y ∝ x^{-r} (or x^{β}) fitted in sliding windows of x.

    Units are those of the inputs (e.g. σ or grains, reduced units σ = m = K = 1); the
    exponents are dimensionless.

    Parameters
    ----------
    x : array_like, shape (n,)
        E.g. grains travelled n, or wavenumbers k in 1/σ (> 0).
    y : array_like, shape (n,)
        E.g. the amplitude in U_p, or Γ_L in 1/τ; points with y ≤ 0 or NaN are left out.
    width, step : float
        Windows (:func:`windows`): hi/lo of each, and the ratio of successive ones
        (dimensionless).
    x_range : tuple of float, optional
        (x_min, x_max) the windows cover; default: all finite points.
    growth : bool
        β of y ∝ x^{β} (e.g. Γ_L against k, t_f against n) instead of the decay exponent r.
    y_error : array_like, shape (n,), optional
        Standard errors of y, in the units of y: weighted fits
        (:func:`~openmm_granular.analysis.fits.fit_power_law`).
    min_points : int
        Fewest points a window must hold to be fitted (else NaN).

    Returns
    -------
    LocalExponents

    Examples
    --------
    A curve that bends from n^{-1/4} to n^{-1/2} at n = 100: the local exponent climbs
    from 1/4 to 1/2.

    >>> import numpy as np
    >>> from openmm_granular.analysis.local import local_exponents
    >>> n = np.arange(10.0, 1000.0)
    >>> a = np.where(n < 100, n ** -0.25, 100 ** 0.25 * n ** -0.5)
    >>> local = local_exponents(n, a, width=2.0, step=2.0)
    >>> local.centre.round(1).tolist()
    [14.1, 28.3, 56.6, 113.1, 226.3, 452.5]
    >>> local.value.round(3).tolist()
    [0.25, 0.25, 0.25, 0.446, 0.5, 0.5]
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"x and y must be 1D arrays of one length, got {x.shape} and {y.shape}")
    e = None if y_error is None else np.asarray(y_error, float)
    ok = np.isfinite(x) & (x > 0)
    lo, hi = (x[ok].min(), x[ok].max()) if x_range is None else x_range
    spans = windows(lo, hi, width=width, step=step)
    value, error, points = _fit_windows(x, y, spans, growth=growth, y_error=e,
                                        min_points=min_points)
    return LocalExponents(np.sqrt(spans[:, 0] * spans[:, 1]), value, error, spans, points,
                          np.full(len(spans), np.nan), np.empty((0, len(spans))))


def ensemble_local_exponents(x, curves, *, width=2.0, step=None, x_range=None, growth=False,
                             min_points=4):
    """Local exponents of an ensemble: of its mean curve, with the spread over members.

    Parameters
    ----------
    x : array_like, shape (n,)
        The common grid (e.g. grains travelled).
    curves : array_like, shape (n_members, n)
        One curve per member (seed, packing) on that grid.
    width, step, x_range, growth, min_points
        As :func:`local_exponents`.

    Returns
    -------
    LocalExponents
        ``value``: the exponents of the mean curve; ``members``: each member's;
        ``spread``: their standard error s/√n_members; ``error``: the larger of the mean
        curve's fit error and ``spread``.

    Examples
    --------
    Two members with exponents 0.4 and 0.6: the mean curve's is near 0.5, the spread 0.1.

    >>> import numpy as np
    >>> from openmm_granular.analysis.local import ensemble_local_exponents
    >>> n = np.arange(10.0, 100.0)
    >>> local = ensemble_local_exponents(n, [n ** -0.4, n ** -0.6], width=3.0, step=3.0)
    >>> local.members.round(3).tolist(), local.spread.round(3).tolist()
    ([[0.4, 0.4], [0.6, 0.6]], [0.1, 0.1])
    """
    x = np.asarray(x, float)
    curves = np.atleast_2d(np.asarray(curves, float))
    if curves.shape[1] != x.size:
        raise ValueError(f"curves must have shape (n_members, {x.size}), got {curves.shape}")
    mean = local_exponents(x, np.nanmean(curves, axis=0), width=width, step=step,
                           x_range=x_range, growth=growth, min_points=min_points)
    members = np.array([_fit_windows(x, c, mean.x_range, growth=growth, y_error=None,
                                     min_points=min_points)[0] for c in curves])
    count = np.sum(np.isfinite(members), axis=0)
    spread = np.full(mean.centre.size, np.nan)
    many = count > 1
    spread[many] = np.nanstd(members[:, many], axis=0, ddof=1) / np.sqrt(count[many])
    error = np.fmax(mean.error, spread)
    return LocalExponents(mean.centre, mean.value, error, mean.x_range, mean.n_points,
                          spread, members)
