"""Fits of decay laws with uncertainties: exponentials and power laws.

Both are straight-line least squares in transformed coordinates (log y against x, or
log y against log x), with the parameter covariance scaled by the residual variance
(s² = RSS/(n − 2), σ_slope² = s²/Σ(u − ū)²), so the stated uncertainty reflects the
scatter of the data about the law.  The fit range is explicit and reported with the result.

Units are those of the inputs (x in grains or σ, y in σ/τ or K).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Fit", "fit_exponential", "fit_power_law"]


@dataclass(frozen=True)
class Fit:
    """A fitted straight line in transformed coordinates.

    Attributes
    ----------
    kind : str
        ``"exponential"`` (y = A e^{-rate x}) or ``"power"`` (y = A x^{-exponent}).
    value : float
        The decay rate (per unit of x) or the exponent.
    error : float
        Its one-standard-deviation uncertainty.
    prefactor : float
        A.
    x_range : tuple of float
        The (inclusive) range of x used.
    n_points : int
        Points inside the range.
    """

    kind: str
    value: float
    error: float
    prefactor: float
    x_range: tuple
    n_points: int

    def __call__(self, x):
        """The fitted law at x."""
        x = np.asarray(x, float)
        if self.kind == "exponential":
            return self.prefactor * np.exp(-self.value * x)
        return self.prefactor * x ** (-self.value)


def _select(x, y, x_range, *, positive_x):
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"x and y must be 1D arrays of one length, got {x.shape} and {y.shape}")
    if x.size == 0:
        raise ValueError("empty profile: nothing to fit")
    lo, hi = (np.nanmin(x), np.nanmax(x)) if x_range is None else x_range
    keep = (x >= lo) & (x <= hi) & np.isfinite(x) & np.isfinite(y)
    if np.any(y[keep] <= 0):
        raise ValueError("y must be > 0 inside the fit range (a decay law is fitted in log y)")
    if positive_x and np.any(x[keep] <= 0):
        raise ValueError("x must be > 0 inside the fit range of a power law")
    if keep.sum() < 3:
        raise ValueError(f"x_range={x_range!r} holds {int(keep.sum())} points; a fit needs >= 3")
    return x[keep], y[keep], (float(lo), float(hi))


def _line(u, w):
    """Ordinary least squares w = a u + b; the slope's error from the residual variance."""
    um, wm = u.mean(), w.mean()
    sxx = np.sum((u - um) ** 2)
    if sxx == 0:
        raise ValueError("all x in the fit range are equal")
    slope = np.sum((u - um) * (w - wm)) / sxx
    intercept = wm - slope * um
    residual = np.sum((w - slope * u - intercept) ** 2) / (u.size - 2)
    return slope, intercept, float(np.sqrt(residual / sxx))


def fit_exponential(x, y, *, x_range=None) -> Fit:
    """Fit y = A exp(-rate x) by least squares on log y.

    Parameters
    ----------
    x : array_like, shape (n,)
        E.g. the distance travelled, in grains.
    y : array_like, shape (n,)
        E.g. the pulse amplitude or energy (> 0 in the range).
    x_range : tuple of float, optional
        Inclusive (x_min, x_max); default: all points.

    Returns
    -------
    Fit
        ``value`` is the rate per unit x.
    """
    u, w, rng = _select(x, y, x_range, positive_x=False)
    slope, intercept, err = _line(u, np.log(w))
    return Fit("exponential", -float(slope), err, float(np.exp(intercept)), rng, int(u.size))


def fit_power_law(x, y, *, x_range=None) -> Fit:
    """Fit y = A x^{-r} by least squares on log y against log x.

    Parameters
    ----------
    x : array_like, shape (n,)
        E.g. the front position, in σ (> 0 in the range).
    y : array_like, shape (n,)
        E.g. the velocity jump at the front (> 0 in the range).
    x_range : tuple of float, optional
        Inclusive (x_min, x_max); default: all points.

    Returns
    -------
    Fit
        ``value`` is the exponent r (positive for a decay).
    """
    u, w, rng = _select(x, y, x_range, positive_x=True)
    slope, intercept, err = _line(np.log(u), np.log(w))
    return Fit("power", -float(slope), err, float(np.exp(intercept)), rng, int(u.size))
