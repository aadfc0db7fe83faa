"""Fits of decay laws with uncertainties: exponentials and power laws.

Both are straight-line least squares in transformed coordinates (log y against x, or
log y against log x), with the parameter covariance scaled by the residual variance
(s² = RSS/(n − 2), σ_slope² = s²/Σ(u − ū)²), so the stated uncertainty reflects the
scatter of the data about the law.  The fit range is explicit and reported with the result.

Fit ranges are either given (``x_range``) or chosen by :func:`fit_regimes`, a documented
and deterministic segmented regression: an exponential early regime, then a power-law late
regime, split where the two fits together leave the least squared residual in log y.

Units are those of the inputs (x in grains or σ, y in σ/τ or K).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Fit", "Regimes", "fit_exponential", "fit_power_law", "fit_regimes",
           "fit_arrival_times", "effective_samples", "usable_errors"]


@dataclass(frozen=True)
class Fit:
    """A fitted straight line in transformed coordinates.

    Attributes
    ----------
    kind : str
        ``"exponential"`` (y = A e^{-rate x}), ``"power"`` (y = A x^{-exponent}) or
        ``"growth"`` (y = A x^{exponent}).
    value : float
        The decay rate, in units of 1/x, or the exponent (dimensionless).
    error : float
        Its one-standard-deviation uncertainty, in the units of ``value``.
    prefactor : float
        A, in the units of y (exponential), y x^{exponent} (power) or y x^{-exponent} (growth).
    x_range : tuple of float
        The (inclusive) range of x used, in the units of x.
    n_points : int
        Points inside the range.
    residual : float
        Sum of squared residuals in log y, dimensionless (the quantity :func:`fit_regimes`
        minimises); for :func:`fit_arrival_times`, of y itself, in the units of y².
    offset : float
        y_0 of y = y_0 + A x^{β}, in the units of y (:func:`fit_arrival_times`; 0 otherwise).
    offset_error : float
        Its uncertainty, in the units of y.

    Examples
    --------
    >>> import numpy as np
    >>> from openmm_granular.analysis.fits import fit_exponential
    >>> n = np.arange(10.0, 200.0)
    >>> fit = fit_exponential(n, 3.0 * np.exp(-0.02 * n))
    >>> fit.kind, round(fit.value, 6), round(fit.prefactor, 6), fit.n_points
    ('exponential', 0.02, 3.0, 190)
    >>> round(float(fit(50.0)), 4)  # 3 e^{-1}
    1.1036
    """

    kind: str
    value: float
    error: float
    prefactor: float
    x_range: tuple
    n_points: int
    residual: float = 0.0
    offset: float = 0.0
    offset_error: float = 0.0

    def __call__(self, x):
        """The fitted law at x."""
        x = np.asarray(x, float)
        if self.kind == "exponential":
            return self.prefactor * np.exp(-self.value * x)
        if self.kind == "growth":
            return self.offset + self.prefactor * x**self.value
        return self.prefactor * x ** (-self.value)

    def as_dict(self):
        """The fit as plain numbers (for JSON summaries)."""
        return dict(kind=self.kind, value=self.value, error=self.error,
                    prefactor=self.prefactor, x_range=list(self.x_range),
                    n_points=self.n_points, offset=self.offset, offset_error=self.offset_error)


def usable_errors(errors):
    """Errors to weight a fit by: the array if every one is finite and > 0, else None.

    A point without an error (NaN, 0) would get an infinite or undefined weight, so the
    fit falls back to equal weights rather than to a subset.

    Examples
    --------
    >>> from openmm_granular.analysis.fits import usable_errors
    >>> usable_errors([0.1, 0.2]).tolist()
    [0.1, 0.2]
    >>> usable_errors([0.1, 0.0]) is None, usable_errors([0.1, float("nan")]) is None
    (True, True)
    """
    e = np.asarray(errors, float)
    return e if e.size and np.all(np.isfinite(e) & (e > 0)) else None


def _select(x, y, x_range, *, positive_x, y_error=None):
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"x and y must be 1D arrays of one length, got {x.shape} and {y.shape}")
    if y_error is not None:
        y_error = np.asarray(y_error, float)
        if y_error.shape != y.shape:
            raise ValueError(f"y_error must have the shape of y, {y.shape}; got {y_error.shape}")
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
    if y_error is not None:
        if not np.all(np.isfinite(y_error[keep]) & (y_error[keep] > 0)):
            raise ValueError("y_error must be finite and > 0 at every point fitted")
        return x[keep], y[keep], (float(lo), float(hi)), y_error[keep]
    return x[keep], y[keep], (float(lo), float(hi))


def _line(u, w, sigma=None):
    """Least squares w = a u + b: slope, intercept, the slope's error, residual sum.

    Without ``sigma``, ordinary least squares and the error from the residual variance.
    With ``sigma`` (the standard errors of w), weighted least squares and the error
    propagated from them, scaled by √(χ²/dof) where that exceeds 1 (the Particle Data
    Group's scale factor): scatter beyond the errors widens it, while a chance alignment of
    a few points cannot shrink it below what the points' own errors allow (three points
    have one degree of freedom: their residuals alone say little).
    """
    weight = np.ones_like(u) if sigma is None else 1.0 / np.asarray(sigma, float) ** 2
    um, wm = np.average(u, weights=weight), np.average(w, weights=weight)
    sxx = np.sum(weight * (u - um) ** 2)
    if sxx == 0:
        raise ValueError("all x in the fit range are equal")
    slope = np.sum(weight * (u - um) * (w - wm)) / sxx
    intercept = wm - slope * um
    residual = w - slope * u - intercept
    rss = float(np.sum(residual ** 2))
    if sigma is None:
        return slope, intercept, float(np.sqrt(rss / (u.size - 2) / sxx)), rss
    chi2 = float(np.sum(weight * residual ** 2))
    scale = max(1.0, np.sqrt(chi2 / (u.size - 2)))
    return slope, intercept, float(scale / np.sqrt(sxx)), rss


def fit_exponential(x, y, *, x_range=None) -> Fit:
    """Fit y = A exp(-rate x) by least squares on log y.

    Parameters
    ----------
    x : array_like, shape (n,)
        E.g. the distance travelled, in grains.
    y : array_like, shape (n,)
        E.g. the pulse amplitude in σ/τ or energy in K (reduced units), > 0 in the range.
    x_range : tuple of float, optional
        Inclusive (x_min, x_max); default: all points.

    Returns
    -------
    Fit
        ``value`` is the rate per unit x.

    Examples
    --------
    >>> from openmm_granular.analysis.fits import fit_exponential
    >>> n = np.arange(10.0, 200.0)
    >>> round(fit_exponential(n, np.exp(-0.02 * n)).value, 6)
    0.02
    >>> fit_exponential(n, np.exp(-0.02 * n), x_range=(50, 100)).n_points
    51
    """
    u, w, rng = _select(x, y, x_range, positive_x=False)
    slope, intercept, err, rss = _line(u, np.log(w))
    return Fit("exponential", -float(slope), err, float(np.exp(intercept)), rng, int(u.size),
               rss)


def fit_power_law(x, y, *, x_range=None, growth=False, y_error=None) -> Fit:
    """Fit y = A x^{-r} (or y = A x^{β}) by least squares on log y against log x.

    Parameters
    ----------
    x : array_like, shape (n,)
        E.g. the front position, in σ (reduced units; > 0 in the range).
    y : array_like, shape (n,)
        E.g. the velocity jump at the front, in σ/τ (> 0 in the range).
    x_range : tuple of float, optional
        Inclusive (x_min, x_max); default: all points.
    growth : bool
        Report the exponent β of y = A x^{β} (e.g. the front's arrival time against its
        position, t_f ~ x_f^{11/10}) instead of the decay exponent r = -β.
    y_error : array_like, shape (n,), optional
        Standard errors of y (> 0): a weighted fit in log y (errors y_error/y), whose
        exponent error is propagated from them and widened by √(χ²/dof) when the points
        scatter more (see :func:`_line`).  Without it, ordinary least squares.

    Returns
    -------
    Fit
        ``value`` is the exponent r (positive for a decay), or β with ``growth=True``.

    Examples
    --------
    >>> from openmm_granular.analysis.fits import fit_power_law
    >>> n = np.arange(10.0, 200.0)
    >>> round(fit_power_law(n, n**-0.5).value, 6)
    0.5
    >>> growth = fit_power_law(n, 0.5 * n**1.1, growth=True)
    >>> growth.kind, round(growth.value, 6), round(growth.prefactor, 6)
    ('growth', 1.1, 0.5)
    """
    if y_error is None:
        u, w, rng = _select(x, y, x_range, positive_x=True)
        sigma = None
    else:
        u, w, rng, e = _select(x, y, x_range, positive_x=True, y_error=y_error)
        sigma = e / w
    slope, intercept, err, rss = _line(np.log(u), np.log(w), sigma)
    if growth:
        return Fit("growth", float(slope), err, float(np.exp(intercept)), rng, int(u.size), rss)
    return Fit("power", -float(slope), err, float(np.exp(intercept)), rng, int(u.size), rss)


def fit_arrival_times(x, t, *, x_range=None) -> Fit:
    """Fit arrival times t = t_0 + A x^{β} with the time origin t_0 free (scipy curve_fit).

    A log-log fit of t against x assumes the law starts at x = 0, t = 0; a pulse that
    forms at some distance, or runs at its own speed before the law sets in, shifts the
    origin and biases β (a front at constant speed seen from t_0 = -9.5 τ over
    x = 50…200 reads β ≈ 1.10, the shock's value).  Freeing t_0 removes that bias.
    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    x : array_like, shape (n,)
        Position of the front, e.g. grains travelled (> 0).
    t : array_like, shape (n,)
        Its arrival time there, in τ.
    x_range : tuple of float, optional
        Inclusive fit range; default all points.

    Returns
    -------
    Fit
        ``kind="growth"``, ``value`` β with its error, ``offset`` t_0 (τ).

    Examples
    --------
    A delayed origin (t_0 = 20 τ) biases the log-log exponent; the free-origin fit
    recovers both:

    >>> from openmm_granular.analysis.fits import fit_arrival_times, fit_power_law
    >>> n = np.arange(10.0, 200.0)
    >>> t = 20.0 + 0.5 * n**1.1
    >>> fit = fit_arrival_times(n, t)
    >>> round(fit.value, 4), round(fit.offset, 4), round(fit.prefactor, 4)
    (1.1, 20.0, 0.5)
    >>> round(fit_power_law(n, t, growth=True).value, 2)
    0.74
    """
    from scipy.optimize import curve_fit

    u, w, rng = _select(x, t, x_range, positive_x=True)
    if u.size < 4:
        raise ValueError(f"x_range={x_range!r} holds {u.size} points; t_0 + A x^β needs >= 4")
    guess = fit_power_law(u, w, growth=True)
    scale = float(np.max(u))

    def law(v, t0, a, beta):
        return t0 + a * (v / scale) ** beta

    p0 = (0.0, guess.prefactor * scale**guess.value, guess.value)
    try:
        coef, cov = curve_fit(law, u, w, p0=p0, bounds=([-np.inf, 0, 0.2], [np.inf, np.inf, 5.0]),
                              maxfev=20000)
    except RuntimeError as exc:  # no convergence: say so rather than return a guess
        raise ValueError(f"arrival-time fit did not converge over {rng}: {exc}") from None
    t0, a, beta = (float(c) for c in coef)
    if not 0.2 + 1e-6 < beta < 5.0 - 1e-6:
        raise ValueError(f"arrival-time fit over {rng} ran to the bound β = {beta:.3g}: "
                         f"t_0, A and β are not separately determined by this range")
    err = np.sqrt(np.diag(cov))
    rss = float(np.sum((w - law(u, *coef)) ** 2))
    return Fit("growth", beta, float(err[2]), a / scale**beta, rng, int(u.size), rss,
               offset=t0, offset_error=float(err[0]))


@dataclass(frozen=True)
class Regimes:
    """An exponential early regime, a power-law late regime, or both in turn.

    Attributes
    ----------
    model : str
        What the data select (see :func:`fit_regimes`): ``"both"``, ``"exponential"``
        (no power-law regime identifiable) or ``"power"`` (no exponential regime, the
        paper's strong-disorder and jammed cases).
    exponential : Fit or None
        The early (or only) exponential fit.
    power : Fit or None
        The late (or only) power-law fit.
    crossover : float or None
        The first x of the power-law regime when ``model == "both"``, in the units of x.
    bic : dict
        The Bayesian information criterion of each candidate model.

    Examples
    --------
    >>> from openmm_granular.analysis.fits import fit_regimes
    >>> n = np.arange(10.0, 200.0)
    >>> regimes = fit_regimes(n, n**-0.5)
    >>> regimes.model, regimes.exponential, regimes.crossover, round(regimes.power.value, 6)
    ('power', None, None, 0.5)
    >>> sorted(regimes.bic)
    ['both', 'exponential', 'power']
    """

    model: str
    exponential: Fit | None
    power: Fit | None
    crossover: float | None
    bic: dict

    def as_dict(self):
        """Plain numbers (for JSON summaries)."""
        return dict(model=self.model, crossover=self.crossover, bic=self.bic,
                    exponential=None if self.exponential is None else self.exponential.as_dict(),
                    power=None if self.power is None else self.power.as_dict())


def _bic(rss, n, k, n_eff=None):
    """BIC of a least-squares fit; with ``n_eff`` the likelihood counts n_eff samples."""
    n_eff = n if n_eff is None else n_eff
    return float(n_eff * np.log(max(rss, 1e-300) / n) + k * np.log(n_eff))


def effective_samples(residuals):
    """n (1 - ρ)/(1 + ρ): independent samples in n residuals of lag-1 autocorrelation ρ > 0.

    The AR(1) estimate; ρ ≤ 0 gives n.  Neighbouring bins of a simulated profile are
    correlated (the pulse spans several grains), so a criterion counting every bin as
    independent would read noise as structure.

    Examples
    --------
    White noise is (nearly) all independent samples; a smooth curve is worth a handful:

    >>> from openmm_granular.analysis.fits import effective_samples
    >>> noise = np.random.default_rng(0).normal(size=1000)
    >>> abs(effective_samples(noise) / 1000 - 1) < 0.05
    True
    >>> round(effective_samples(np.sin(np.linspace(0.0, 3.0, 1000))), 4)
    5.0251
    """
    r = np.asarray(residuals, float)
    r = r - r.mean()
    denominator = float(np.sum(r * r))
    rho = float(np.sum(r[1:] * r[:-1]) / denominator) if denominator > 0 else 0.0
    rho = min(max(rho, 0.0), 0.99)
    return max(r.size * (1.0 - rho) / (1.0 + rho), 5.0)


def _broken_line(u, w, xc):
    """Continuous exponential-then-power law in log y: least squares for a given crossover.

    ln y = a - b min(x, x_c) - r max(0, ln x - ln x_c): linear in (a, b, r) for fixed x_c.
    Returns the coefficients, their covariance (residual variance s² = RSS/(n - 4), four
    parameters with x_c) and the RSS.
    """
    design = np.column_stack([np.ones_like(u), -np.minimum(u, xc),
                              -np.maximum(0.0, np.log(u) - np.log(xc))])
    coef, _, rank, _ = np.linalg.lstsq(design, w, rcond=None)
    rss = float(np.sum((w - design @ coef) ** 2))
    if rank < 3:
        return coef, np.full((3, 3), np.inf), rss
    s2 = rss / max(u.size - 4, 1)
    return coef, s2 * np.linalg.inv(design.T @ design), rss


def fit_regimes(x, y, *, x_range=None, min_points=5, min_ratio=1.5,
                min_evidence=10.0) -> Regimes:
    """Choose and fit the decay regimes of y(x) automatically: exponential, power law, or both.

    Criterion (deterministic, documented):

    1. Continuous segmented regression: for every crossover x_c at a data point (with at
       least ``min_points`` points on each side, and x_max/x_c >= ``min_ratio``: a power
       law over less than that range is indistinguishable from any other smooth decay),
       the least-squares fit of
       ln y = a - b min(x, x_c) - r max(0, ln x - ln x_c), an exponential e^{-b x} up to
       x_c continued by a power law x^{-r} from x_c on, the two meeting at x_c; the x_c
       with the smallest squared residual in ln y wins (ties: the earliest).  Continuity
       keeps a step or a single outlier from passing for a change of law.
    2. Model choice by the Bayesian information criterion
       BIC = n_eff ln(RSS/n) + k ln n_eff among a single exponential (k = 2), a single
       power law (k = 2) and the broken law (k = 4: a, b, r, x_c); the lowest BIC wins.
       Neighbouring bins are correlated, so the likelihood counts n_eff = n (1-ρ)/(1+ρ)
       independent samples (:func:`effective_samples`), ρ the lag-1 autocorrelation of
       the broken law's residuals (the same n_eff for the three models).  The broken law
       must beat the better single law by ΔBIC >= ``min_evidence`` (default 10, "very
       strong" evidence on the scale of Kass & Raftery, J. Am. Stat. Assoc. 90, 773
       (1995)); otherwise the single law stands.

    The stated errors (residual-based) are lower bounds for correlated data: ensemble
    studies quote the seed-to-seed scatter too.  The chosen model and crossover are
    shown on every plot.  All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    x : array_like, shape (n,)
        Distance travelled (> 0), e.g. in grains.
    y : array_like, shape (n,)
        Amplitude in σ/τ or energy in K (> 0).
    x_range : tuple of float, optional
        Restrict the fits to this inclusive range first, in the units of x.
    min_points : int
        Fewest points in each regime of a split (>= 3).
    min_ratio : float
        Smallest x_max/x_c of a late power-law regime (> 1), dimensionless.
    min_evidence : float
        ΔBIC by which two regimes must beat one (>= 0), dimensionless.

    Returns
    -------
    Regimes

    Examples
    --------
    An exponential e^{-0.05 n} up to n = 51, continued by a power law n^{-1.5}:

    >>> from openmm_granular.analysis.fits import fit_regimes
    >>> n = np.arange(5.0, 400.0, 2.0)
    >>> y = np.exp(-0.05 * np.minimum(n, 51.0) - 1.5 * np.maximum(0.0, np.log(n / 51.0)))
    >>> regimes = fit_regimes(n, y)
    >>> regimes.model, regimes.crossover
    ('both', 51.0)
    >>> round(regimes.exponential.value, 4), round(regimes.power.value, 4)
    (0.05, 1.5)
    >>> fit_regimes(n, np.exp(-0.02 * n)).model
    'exponential'
    """
    if int(min_points) != min_points or min_points < 3:
        raise ValueError(f"min_points={min_points!r} must be an integer >= 3")
    if not (np.isfinite(min_ratio) and min_ratio > 1):
        raise ValueError(f"min_ratio={min_ratio!r} must be > 1 (x_max / x_c of the power law)")
    u, w, _ = _select(x, y, x_range, positive_x=True)
    order = np.argsort(u, kind="stable")
    u, w = u[order], np.log(w[order])
    n = u.size
    exponential = fit_exponential(u, np.exp(w))
    power = fit_power_law(u, np.exp(w))
    best = None
    for k in range(min_points, n - min_points + 1):
        if u[k] == u[k - 1] or u[-1] < min_ratio * u[k]:
            continue
        coef, cov, rss = _broken_line(u, w, u[k])
        if best is None or rss < best[0]:
            best = (rss, k, coef, cov)
    if best is None:
        n_eff = effective_samples(w - np.log(exponential(u)))
    else:
        rss, k, (a, b, r), _ = best
        xc = u[k]
        n_eff = effective_samples(w - (a - b * np.minimum(u, xc)
                                       - r * np.maximum(0.0, np.log(u / xc))))
    bic = dict(exponential=_bic(exponential.residual, n, 2, n_eff),
               power=_bic(power.residual, n, 2, n_eff))
    if best is not None:
        bic["both"] = _bic(best[0], n, 4, n_eff)
    single = min(("exponential", "power"), key=bic.get)
    model = ("both" if "both" in bic and bic["both"] <= bic[single] - min_evidence
             else single)
    if model == "exponential":
        return Regimes("exponential", exponential, None, None, bic)
    if model == "power":
        return Regimes("power", None, power, None, bic)
    rss, k, (a, b, r), cov = best
    xc = float(u[k])
    err = np.sqrt(np.diag(cov))
    early = Fit("exponential", float(b), float(err[1]), float(np.exp(a)),
                (float(u[0]), float(u[k - 1])), k, rss)
    late = Fit("power", float(r), float(err[2]), float(np.exp(a - b * xc) * xc**r),
               (xc, float(u[-1])), n - k, rss)
    return Regimes("both", early, late, xc, bic)
