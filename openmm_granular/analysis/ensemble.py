"""Averages over disorder realisations (seeds), with standard errors.

The paper's decay curves are ensemble means: one curve per seed, put on a common grid
(e.g. grains travelled), then averaged point by point.  A fitted number (a decay rate, an
exponent) is quoted with the larger of two uncertainties: the fit's own (residual-based)
error on the mean curve, and the standard error of the per-seed fits, because the
residuals of neighbouring bins are correlated and a single fit underestimates its error.

Pure numpy; units are those of the inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Mean", "on_grid", "ensemble_mean", "mean_and_error", "combined_error"]


@dataclass(frozen=True)
class Mean:
    """A point-by-point ensemble mean.

    Attributes
    ----------
    mean : ndarray
        Mean over the realisations that have a value at each point (NaN where none has).
    error : ndarray
        Standard error of the mean, s/√n_i (NaN where fewer than two realisations).
    count : ndarray of int
        n_i, the realisations contributing at each point.

    Examples
    --------
    >>> from openmm_granular.analysis.ensemble import ensemble_mean
    >>> m = ensemble_mean([[1.0, 2.0], [3.0, 4.0]])
    >>> m.mean.tolist(), m.error.tolist(), m.count.tolist()
    ([2.0, 3.0], [1.0, 1.0], [2, 2])
    """

    mean: np.ndarray
    error: np.ndarray
    count: np.ndarray


def on_grid(x, y, grid):
    """A curve resampled onto ``grid`` by linear interpolation, NaN outside its x range.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        The curve (NaN points are dropped; x need not be sorted).
    grid : array_like, shape (n_grid,)
        Where to evaluate it, in the units of x.

    Returns
    -------
    ndarray, shape (n_grid,)
        The curve at ``grid``, in the units of y.

    Examples
    --------
    >>> from openmm_granular.analysis.ensemble import on_grid
    >>> on_grid([2.0, 0.0, 1.0], [20.0, 0.0, 10.0], [0.5, 1.5, 3.0]).tolist()
    [5.0, 15.0, nan]
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    grid = np.asarray(grid, float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x and y must be 1D arrays of one length, got {x.shape} and {y.shape}")
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return np.full(grid.shape, np.nan)
    order = np.argsort(x[ok], kind="stable")
    xs, ys = x[ok][order], y[ok][order]
    out = np.interp(grid, xs, ys)
    out[(grid < xs[0]) | (grid > xs[-1])] = np.nan
    return out


def ensemble_mean(curves) -> Mean:
    """Point-by-point mean and standard error of curves on a common grid.

    Parameters
    ----------
    curves : array_like, shape (n_realisations, n_grid)
        In the units of the quantity averaged; NaN marks a missing point (e.g. a pulse
        that did not get that far).

    Returns
    -------
    Mean

    Examples
    --------
    Two realisations, the second one reaching further:

    >>> import numpy as np
    >>> from openmm_granular.analysis.ensemble import ensemble_mean
    >>> m = ensemble_mean([[1.0, 2.0, np.nan], [3.0, 4.0, 5.0]])
    >>> m.mean.tolist(), m.count.tolist()
    ([2.0, 3.0, 5.0], [2, 2, 1])
    >>> m.error.tolist()  # s/√2 = √2/√2; undefined from one realisation
    [1.0, 1.0, nan]
    """
    c = np.asarray(curves, float)
    if c.ndim != 2 or c.shape[0] == 0:
        raise ValueError(f"curves must have shape (n_realisations >= 1, m), got {c.shape}")
    count = np.isfinite(c).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        total = np.nansum(c, axis=0)
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        square = np.nansum((c - mean) ** 2, axis=0)
        error = np.where(count > 1, np.sqrt(square / np.maximum(count - 1, 1)
                                            / np.maximum(count, 1)), np.nan)
    return Mean(mean, error, count)


def mean_and_error(values):
    """Mean of finite values and its standard error (NaN error for fewer than two).

    Parameters
    ----------
    values : array_like
        E.g. a decay rate fitted to each seed.

    Returns
    -------
    mean, error : float
        In the units of ``values``.

    Examples
    --------
    >>> from openmm_granular.analysis.ensemble import mean_and_error
    >>> mean, error = mean_and_error([1.0, 2.0, 3.0, float("nan")])
    >>> mean, round(error, 4)  # s = 1, s/√3
    (2.0, 0.5774)
    """
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise ValueError("no finite values to average")
    error = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")
    return float(v.mean()), error


def combined_error(fit_error, seed_error):
    """The uncertainty quoted for an ensemble fit: the larger of the two, ignoring NaN.

    Examples
    --------
    >>> from openmm_granular.analysis.ensemble import combined_error
    >>> combined_error(0.1, 0.3), combined_error(0.1, float("nan"))
    (0.3, 0.1)
    """
    errors = [e for e in (fit_error, seed_error) if np.isfinite(e)]
    return float(max(errors)) if errors else float("nan")
