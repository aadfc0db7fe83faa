"""Attenuation of the leading disturbance: amplitude, energy and front against distance.

From the ``bins`` stream of one impulse run (bin-averaged v_x(x, t) and the per-bin
energies) this module measures, against the distance travelled n in grains:

- the amplitude of the leading disturbance, the largest bin-averaged v_x that passes each
  bin (:func:`~openmm_granular.analysis.fronts.arrivals`): the solitary wave's peak while it
  exists, the velocity jump at the front of the triangular shock later (the shock's
  velocity rises towards its front, φ ~ (x/t)^5);
- the time it arrives there, t_f(x_f), for the shock scaling t_f ~ x_f^{11/10};
- the solitary-wave energy T_n (kinetic + potential within a window around the tracked
  leading pulse, :func:`~openmm_granular.analysis.fronts.track_pulse`);

and fits the decay laws (:func:`analyse`): exponential and power-law regimes, chosen
automatically (:func:`~openmm_granular.analysis.fits.fit_regimes`) or in given ranges.

Reduced units: x in σ, n in grains (x / grain spacing), t in τ, v in σ/τ, energies in K.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .fits import (Fit, Regimes, fit_arrival_times, fit_exponential, fit_power_law,
                   fit_regimes)
from .fronts import arrivals, track_front, track_pulse
from ..engine.model.impulse import Bins

__all__ = ["Profile", "Attenuation", "profile", "profile_of_run", "analyse",
           "DEFAULT_SKIP"]

#: Grains left out of the fits at each end: the impulse needs ~10 grains to form the
#: solitary wave, and the free far end reflects it (the last grains fly off at ~2 v_m;
#: measured at N = 4000, the amplitude rises over the last ~15 grains).
DEFAULT_SKIP = (10.0, 20.0)


@dataclass(frozen=True)
class Profile:
    """What one run says about its leading disturbance, bin by bin and report by report.

    All quantities in reduced units (σ = m = K = 1).

    Attributes
    ----------
    distance : ndarray, shape (n_bins,)
        Grains travelled at each bin centre, (x - x_0)/spacing (x_0: centre of bin 0).
    arrival : ndarray, shape (n_bins,)
        Time the largest pulse passes each bin, in τ.
    amplitude : ndarray, shape (n_bins,)
        Its bin-averaged v_x there, in σ/τ.
    pulse_distance : ndarray, shape (n_t,)
        Grains travelled by the tracked leading pulse at each report.
    pulse_energy : ndarray, shape (n_t,)
        Its energy T (kinetic + potential within the window), in K.
    front_distance : ndarray, shape (n_t,)
        Leading edge x_f (where v_x first exceeds ``front_level``), in grains.
    front_jump : ndarray, shape (n_t,)
        Velocity jump at the leading edge, in σ/τ.
    time : ndarray, shape (n_t,)
        Report times, in τ.
    spacing : float
        Grain spacing along x used for n, in σ.
    skip : tuple of float
        Grains left out at the start and the end (:data:`DEFAULT_SKIP`).
    span : float
        Grains travelled at the packing's last grain (NaN if unknown: then the end is
        the last bin with an amplitude).

    Examples
    --------
    >>> import numpy as np
    >>> from openmm_granular.analysis.attenuation import profile
    >>> x, time = np.arange(200.0), np.arange(0.0, 150.0, 0.25)
    >>> vx = 0.01 * np.exp(-0.02 * x) * np.exp(-(x - time[:, None]) ** 2 / 4.5)
    >>> p = profile(x, time, vx)
    >>> p.skip, float(p.distance[p.usable].min()), float(p.distance[p.usable].max())
    ((10.0, 20.0), 10.0, 131.0)
    """

    distance: np.ndarray
    arrival: np.ndarray
    amplitude: np.ndarray
    pulse_distance: np.ndarray
    pulse_energy: np.ndarray
    front_distance: np.ndarray
    front_jump: np.ndarray
    time: np.ndarray
    spacing: float
    skip: tuple
    span: float = float("nan")

    @property
    def usable(self):
        """Bins inside the fit domain.

        From ``skip[0]`` grains on, up to ``skip[1]`` grains before whichever comes first:
        the packing's last grain (beyond it, grains flying off would pass for a pulse) or
        the leading edge at the last report (bins ahead of it never saw the pulse, only
        its tail), and only bins with a finite, positive amplitude.
        """
        lo, hi = self.skip
        ends = [self.span, self.front_distance[-1] if self.front_distance.size else np.nan]
        ends = [e for e in ends if np.isfinite(e)]
        end = min(ends) if ends else np.nanmax(
            np.where(np.isfinite(self.amplitude), self.distance, np.nan))
        return ((self.distance >= lo) & (self.distance <= end - hi)
                & np.isfinite(self.amplitude) & (self.amplitude > 0))


def profile(x, time, vx, *, kinetic=None, potential=None, spacing=1.0, front_level=None,
            skip=DEFAULT_SKIP, window=3.0, last_grain=None):
    """Measure the leading disturbance of one run.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    x : ndarray, shape (n_bins,)
        Bin centres, in σ.
    time : ndarray, shape (n_t,)
        Report times, in τ (equally spaced).
    vx : ndarray, shape (n_t, n_bins)
        Bin-averaged v_x, in σ/τ.
    kinetic, potential : ndarray, shape (n_t, n_bins), optional
        Per-bin energies, in K (for the pulse energy).
    spacing : float
        Distance between successive grains (layers) along x, in σ: √3/2 for the
        ``"layers"`` hexagonal lattice, 1 for ``"rows"`` and for jammed packings (mean
        diameter).
    front_level : float, optional
        Velocity marking the leading edge, in σ/τ; default 2 % of the largest v_x.
    skip : tuple of float
        Grains left out of the fits at the start and at the end.
    window : float
        Half-width of the pulse-energy window, in σ.
    last_grain : float, optional
        x of the packing's last grain, in σ: the far end, from which ``skip[1]`` counts.

    Returns
    -------
    Profile

    Warns
    -----
    UserWarning
        When no grain is usable (:attr:`Profile.usable`): the front did not travel past
        ``skip[0] + skip[1]`` grains, so every fit of this profile would be empty.

    Examples
    --------
    A Gaussian pulse moving at 1 σ/τ along 200 bins 1 σ wide, its amplitude decaying as
    0.01 e^{-0.02 n}:

    >>> import numpy as np
    >>> from openmm_granular.analysis.attenuation import profile
    >>> x, time = np.arange(200.0), np.arange(0.0, 150.0, 0.25)
    >>> vx = 0.01 * np.exp(-0.02 * x) * np.exp(-(x - time[:, None]) ** 2 / 4.5)
    >>> p = profile(x, time, vx)
    >>> u = p.usable
    >>> bool(np.allclose(p.amplitude[u], 0.01 * np.exp(-0.02 * p.distance[u])))
    True
    >>> bool(np.allclose(p.arrival[u], p.distance[u], atol=1e-3))  # t = x / (1 σ/τ)
    True
    >>> bool(np.allclose(p.pulse_distance[100:], time[100:], atol=0.5))
    True
    """
    x = np.asarray(x, float)
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing={spacing!r} must be a grain spacing > 0 (in σ)")
    if len(skip) != 2 or not all(np.isfinite(s) and s >= 0 for s in skip):
        raise ValueError(f"skip={skip!r} must be two numbers of grains >= 0")
    t_peak, v_peak = arrivals(time, vx)
    if front_level is None:
        front_level = 0.02 * float(np.nanmax(vx))
    front, jump = track_front(x, vx, level=front_level)
    pulse = track_pulse(x, time, vx, kinetic=kinetic, potential=potential, window=window)
    x0 = x[0]
    result = Profile(distance=(x - x0) / spacing, arrival=t_peak, amplitude=v_peak,
                     pulse_distance=(pulse.position - x0) / spacing,
                     pulse_energy=pulse.energy, front_distance=(front - x0) / spacing,
                     front_jump=jump, time=np.asarray(time, float), spacing=float(spacing),
                     skip=(float(skip[0]), float(skip[1])),
                     span=float("nan") if last_grain is None else (last_grain - x0) / spacing)
    if not result.usable.any():
        reached = result.front_distance[-1] if result.front_distance.size else float("nan")
        warnings.warn(f"no grain is usable: skip={skip!r} leaves out {skip[0]:g} grains "
                      f"after the impact and {skip[1]:g} before the leading edge, which "
                      f"reached {reached:.1f} grains (the packing spans {result.span:.1f}); "
                      f"run longer, on a longer packing, or pass a smaller skip",
                      stacklevel=2)
    return result


def profile_of_run(run, *, spacing=1.0, **options):
    """:func:`profile` of an :class:`~openmm_granular.engine.runfile.reader.Run` or a loaded run file.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    run : Run or dict
        What :func:`~openmm_granular.engine.run.impulse_run.run_impulse` returns or
        :func:`~openmm_granular.engine.runfile.reader.load_run` reads.
    spacing : float
        Grain spacing along x, in σ (see :func:`profile`).
    **options
        Passed to :func:`profile`.

    Examples
    --------
    >>> import numpy as np
    >>> import openmm_granular as g
    >>> from openmm_granular.analysis.attenuation import profile_of_run
    >>> run = g.run_impulse(g.hexagonal(30, 4), 0.01, steps=400, interval=20,
    ...                     platform="Reference")
    >>> p = profile_of_run(run, spacing=np.sqrt(3) / 2, skip=(1.0, 1.0))  # a short run
    >>> p.distance.size == run.bins.count, p.time.size == run.streams["bins"]["time"].size
    (True, True)
    >>> int(p.usable.sum()) > 0
    True
    >>> round(float(p.span), 4)  # the last of 30 layers
    29.0
    >>> bool(p.front_distance[-1] > p.front_distance[0])  # the front has moved on
    True
    """
    if isinstance(run, dict):
        b, p, packing = run["bins"], run["parameters"], run["packing"]
        centers = Bins(p["bin_origin"], p["bin_width"], int(p["bin_count"])).centers
    else:
        b, centers, packing = run.streams["bins"], run.bins.centers, run.packing
    options.setdefault("last_grain", float(packing.positions[:, 0].max()))
    return profile(centers, b["time"], b["vx"], kinetic=b["kinetic_bin"],
                   potential=b["potential_bin"], spacing=spacing, **options)


@dataclass(frozen=True)
class Attenuation:
    """The decay laws of one amplitude curve.

    Attributes
    ----------
    regimes : Regimes
        Exponential and power-law regimes of the amplitude against n (the chosen model,
        the crossover, both fits).
    exponential : Fit or None
        Amplitude ∝ exp(-rate n): ``value`` is the rate per grain (None if not
        identifiable).
    power : Fit or None
        Amplitude ∝ n^{-r} in the late regime: ``value`` is r (None if not identifiable).
    shock_time : Fit or None
        Arrival time t_f = A n^{β} over the power-law range, the origin at the impact
        (n = 0, t = 0) as in the paper's similarity solution: ``value`` is β.
    shock_time_free_origin : Fit or None
        The same with t_0 free, t_f = t_0 + A n^{β}
        (:func:`~openmm_granular.analysis.fits.fit_arrival_times`); it removes the bias of a
        delayed origin but is ill-conditioned over short ranges (None if it fails).
    automatic : bool
        True if the ranges were chosen by :func:`~openmm_granular.analysis.fits.fit_regimes`.

    Examples
    --------
    >>> import numpy as np
    >>> from openmm_granular.analysis.attenuation import analyse
    >>> n = np.arange(10.0, 200.0)
    >>> result = analyse(n, np.exp(-0.02 * n))
    >>> result.automatic, result.regimes.model, round(result.exponential.value, 6)
    (True, 'exponential', 0.02)
    >>> result.power is None, result.as_dict()["model"]
    (True, 'exponential')
    """

    regimes: Regimes
    exponential: Fit | None
    power: Fit | None
    shock_time: Fit | None
    automatic: bool
    shock_time_free_origin: Fit | None = None

    def as_dict(self):
        """Plain numbers (for JSON summaries)."""
        return dict(model=self.regimes.model, crossover=self.regimes.crossover,
                    automatic=self.automatic, bic=self.regimes.bic,
                    exponential=None if self.exponential is None else self.exponential.as_dict(),
                    power=None if self.power is None else self.power.as_dict(),
                    shock_time=None if self.shock_time is None else self.shock_time.as_dict(),
                    shock_time_free_origin=None if self.shock_time_free_origin is None
                    else self.shock_time_free_origin.as_dict())


def analyse(distance, amplitude, arrival=None, *, exponential_range=None, power_range=None,
            min_points=5):
    """Fit the decay laws of an amplitude curve against grains travelled.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    distance : array_like, shape (n,)
        Grains travelled (> 0), e.g. ``Profile.distance[Profile.usable]``.
    amplitude : array_like, shape (n,)
        Amplitude there, in σ/τ (an ensemble mean or one run).
    arrival : array_like, shape (n,), optional
        Arrival time there, in τ, for the shock scaling t_f ∝ n^β.
    exponential_range, power_range : tuple of float, optional
        Fit ranges in grains.  If both are None they are chosen automatically
        (:func:`~openmm_granular.analysis.fits.fit_regimes`); if either is given, each given range
        is fitted and the other law is left out.
    min_points : int
        Fewest points in each automatic regime.

    Returns
    -------
    Attenuation

    Examples
    --------
    A power-law decay n^{-1/2} with shock-like arrival times t_f = 0.5 n^{1.1}:

    >>> import numpy as np
    >>> from openmm_granular.analysis.attenuation import analyse
    >>> n = np.arange(10.0, 200.0)
    >>> result = analyse(n, n**-0.5, 0.5 * n**1.1)
    >>> result.regimes.model, round(result.power.value, 6), round(result.shock_time.value, 6)
    ('power', 0.5, 1.1)
    >>> round(result.shock_time_free_origin.value, 4)
    1.1

    A given range fits that law only:

    >>> result = analyse(n, np.exp(-0.02 * n), exponential_range=(20, 100))
    >>> result.automatic, result.exponential.x_range, round(result.exponential.value, 6)
    (False, (20.0, 100.0), 0.02)
    """
    automatic = exponential_range is None and power_range is None
    if automatic:
        regimes = fit_regimes(distance, amplitude, min_points=min_points)
    else:
        exponential = (None if exponential_range is None else
                       fit_exponential(distance, amplitude, x_range=exponential_range))
        power = (None if power_range is None else
                 fit_power_law(distance, amplitude, x_range=power_range))
        model = "both" if exponential and power else ("power" if power else "exponential")
        regimes = Regimes(model, exponential, power,
                          power.x_range[0] if model == "both" else None, {})
    shock = free = None
    if regimes.power is not None and arrival is not None:
        shock = fit_power_law(distance, arrival, x_range=regimes.power.x_range, growth=True)
        try:
            free = fit_arrival_times(distance, arrival, x_range=regimes.power.x_range)
        except ValueError:
            free = None
    return Attenuation(regimes, regimes.exponential, regimes.power, shock, automatic, free)
