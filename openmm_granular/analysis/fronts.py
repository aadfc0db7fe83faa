"""Tracking the leading pulse and the shock front in bin-averaged velocity profiles.

Input: the ``bins`` stream of a run (bin centres x in σ, v_x(x, t) in σ/τ, and optionally
the per-bin kinetic and potential energies in K).  Pure numpy: no OpenMM.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PulseTrack", "track_pulse", "track_front", "arrivals"]


@dataclass(frozen=True)
class PulseTrack:
    """The leading pulse at every report.

    All quantities in reduced units (σ = m = K = 1).

    Attributes
    ----------
    time : ndarray, shape (n_t,)
        In τ.
    position : ndarray, shape (n_t,)
        Peak position, in σ (sub-bin, from a parabola through log v around the top bin).
    amplitude : ndarray, shape (n_t,)
        Peak bin-averaged v_x (from the same parabola), in σ/τ; for a pulse ~5 bins wide
        this is good to a few per cent at a single report (:func:`arrivals` gives the
        amplitude bin by bin to ~0.1 %).
    width : ndarray, shape (n_t,)
        Full width at half maximum, in σ (linear interpolation between bins).
    energy : ndarray, shape (n_t,)
        Kinetic plus potential energy of the bins within ``window`` of the peak, in K
        (NaN when the energies are not given).

    Examples
    --------
    >>> import numpy as np
    >>> from openmm_granular.analysis.fronts import track_pulse
    >>> x, t = np.arange(100.0), np.arange(20.0)
    >>> vx = 0.01 * np.exp(-(x - 10.3 - 2.0 * t[:, None]) ** 2 / 8.0)
    >>> track = track_pulse(x, t, vx)
    >>> track.position.shape, round(float(track.amplitude[5]), 6)
    ((20,), 0.01)
    >>> bool(np.all(np.isnan(track.energy)))  # no energies given
    True
    """

    time: np.ndarray
    position: np.ndarray
    amplitude: np.ndarray
    width: np.ndarray
    energy: np.ndarray


def _leading_peak(v, threshold):
    """Index of the local maximum nearest behind the front-most bin above ``threshold``."""
    above = np.flatnonzero(np.nan_to_num(v, nan=-np.inf) > threshold)
    if above.size == 0:
        return -1
    k = above[-1]
    while k > 0 and np.nan_to_num(v[k - 1], nan=-np.inf) >= v[k]:
        k -= 1
    return k


def track_pulse(x, time, vx, *, kinetic=None, potential=None, threshold=0.1, window=3.0):
    """Follow the leading pulse of v_x(x, t).

    At each report the pulse is the local maximum nearest behind the front-most bin where
    v_x exceeds ``threshold`` × (largest v_x at that report).
    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    x : ndarray, shape (n_bins,)
        Bin centres, in σ.
    time : ndarray, shape (n_t,)
        Report times, in τ.
    vx : ndarray, shape (n_t, n_bins)
        Bin-averaged v_x, in σ/τ (NaN in empty bins).
    kinetic, potential : ndarray, shape (n_t, n_bins), optional
        Per-bin energies, in K (the ``bins`` stream's ``kinetic_bin``, ``potential_bin``).
    threshold : float
        Relative level (dimensionless, 0 < threshold < 1) that marks the front of the disturbance.
    window : float
        Half-width of the energy window around the peak, in σ (the solitary wave spans
        about 5 grains).

    Returns
    -------
    PulseTrack
        NaN where no pulse is found (e.g. before the impulse has left bin 0).

    Examples
    --------
    A Gaussian pulse (amplitude 0.01 σ/τ, standard deviation 2 σ) moving at 2 σ/τ from
    x = 10.3 σ, between bin centres:

    >>> import numpy as np
    >>> from openmm_granular.analysis.fronts import track_pulse
    >>> x, t = np.arange(100.0), np.arange(20.0)
    >>> vx = 0.01 * np.exp(-(x - 10.3 - 2.0 * t[:, None]) ** 2 / (2 * 2.0**2))
    >>> track = track_pulse(x, t, vx)
    >>> bool(np.allclose(track.position, 10.3 + 2.0 * t))
    True
    >>> bool(np.allclose(track.amplitude, 0.01))
    True
    >>> round(float(track.width[0]), 2)  # FWHM 2√(2 ln 2) × 2 σ = 4.71 σ, between bins
    4.73
    >>> e = 0.5 * vx**2  # energies per bin: the window sums them around the peak
    >>> track = track_pulse(x, t, vx, kinetic=e, potential=e, window=20.0)
    >>> bool(np.allclose(track.energy, np.sum(vx[0] ** 2)))
    True
    """
    x = np.asarray(x, float)
    vx = np.asarray(vx, float)
    if vx.ndim != 2 or vx.shape[1] != x.size or vx.shape[0] != np.size(time):
        raise ValueError(f"vx must have shape (len(time), len(x)) = ({np.size(time)}, "
                         f"{x.size}), got {vx.shape}")
    if x.size < 3:
        raise ValueError("empty profile: need at least 3 bins to track a pulse")
    if not 0 < threshold < 1:
        raise ValueError(f"threshold={threshold!r} must be in (0, 1)")
    dx = float(np.mean(np.diff(x)))
    n_t = vx.shape[0]
    out = {k: np.full(n_t, np.nan) for k in ("position", "amplitude", "width", "energy")}
    for t in range(n_t):
        v = vx[t]
        top = np.nanmax(v) if np.any(np.isfinite(v)) else np.nan
        if not top > 0:
            continue
        k = _leading_peak(v, threshold * top)
        if k <= 0 or k >= x.size - 1 or not np.all(v[k - 1:k + 2] > 0):
            continue
        y0, y1, y2 = np.log(v[k - 1:k + 2])
        curvature = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / curvature if curvature < 0 else 0.0
        out["position"][t] = x[k] + shift * dx
        out["amplitude"][t] = np.exp(y1 - 0.25 * (y0 - y2) * shift)
        half = 0.5 * out["amplitude"][t]
        left, right = k, k
        while left > 0 and v[left - 1] > half:
            left -= 1
        while right < x.size - 1 and v[right + 1] > half:
            right += 1
        if left > 0 and right < x.size - 1:
            xl = x[left - 1] + (half - v[left - 1]) / (v[left] - v[left - 1]) * dx
            xr = x[right] + (v[right] - half) / (v[right] - v[right + 1]) * dx
            out["width"][t] = xr - xl
        if kinetic is not None and potential is not None:
            near = np.abs(x - out["position"][t]) <= window
            out["energy"][t] = np.nansum(np.asarray(kinetic)[t, near]
                                         + np.asarray(potential)[t, near])
    return PulseTrack(np.asarray(time, float), **out)


def track_front(x, vx, *, level):
    """Leading edge of the disturbance: the front-most x where v_x exceeds ``level``.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    x : ndarray, shape (n_bins,)
        Bin centres, in σ.
    vx : ndarray, shape (n_t, n_bins)
        Bin-averaged v_x, in σ/τ.
    level : float
        Absolute velocity that marks the front, in σ/τ (above the noise of the trailing
        waves, e.g. a few per cent of U_p).

    Returns
    -------
    position : ndarray, shape (n_t,)
        Front position x_f, in σ, interpolated linearly to where v_x crosses ``level``
        (NaN when nothing exceeds it).
    jump : ndarray, shape (n_t,)
        The velocity jump at the front: the largest v_x within 5 bins behind x_f, σ/τ.

    Examples
    --------
    A front of 0.01 σ/τ that falls to zero over 4 σ, its foot at 20.3 + 3t σ:

    >>> import numpy as np
    >>> from openmm_granular.analysis.fronts import track_front
    >>> x, t = np.arange(100.0), np.arange(20.0)
    >>> foot = 20.3 + 3.0 * t
    >>> vx = 0.01 * np.clip((foot[:, None] - x) / 4.0, 0.0, 1.0)
    >>> position, jump = track_front(x, vx, level=0.005)
    >>> bool(np.allclose(position, foot - 2.0)), bool(np.allclose(jump, 0.01))
    (True, True)
    >>> bool(np.isnan(track_front(x, vx, level=0.02)[0]).all())  # nothing exceeds it
    True
    """
    x = np.asarray(x, float)
    vx = np.asarray(vx, float)
    if vx.ndim != 2 or vx.shape[1] != x.size:
        raise ValueError(f"vx must have shape (n_t, {x.size}), got {vx.shape}")
    if not (np.isfinite(level) and level > 0):
        raise ValueError(f"level={level!r} must be a velocity > 0 (in σ/τ)")
    position = np.full(vx.shape[0], np.nan)
    jump = np.full(vx.shape[0], np.nan)
    for t, v in enumerate(np.nan_to_num(vx, nan=0.0)):
        above = np.flatnonzero(v > level)
        if above.size == 0:
            continue
        k = above[-1]
        if k + 1 < x.size:
            position[t] = x[k] + (v[k] - level) / (v[k] - v[k + 1]) * (x[k + 1] - x[k])
        else:
            position[t] = x[k]
        jump[t] = v[max(0, k - 5):k + 1].max()
    return position, jump


def arrivals(time, vx):
    """When and how strongly the largest pulse passes each bin.

    For each bin, the report with the largest v_x, refined by a parabola through it and
    its two neighbours in time: the pulse's arrival time and amplitude there.  With the
    reports a small fraction of the pulse's passage time apart (e.g. every 20 steps at the
    default dt) the amplitude is accurate to ~0.1 %.
    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    time : ndarray, shape (n_t,)
        Report times, in τ (equally spaced).
    vx : ndarray, shape (n_t, n_bins)
        Bin-averaged v_x, in σ/τ.

    Returns
    -------
    t_peak, v_peak : ndarray, shape (n_bins,)
        In τ and σ/τ; NaN for empty bins and for maxima at the first or last report.

    Examples
    --------
    A Gaussian pulse at 0.9 σ/τ whose amplitude decays as 0.01 e^{-0.02 x}, reported
    every 0.1 τ:

    >>> import numpy as np
    >>> from openmm_granular.analysis.fronts import arrivals
    >>> time, x = np.arange(0.0, 60.0, 0.1), np.arange(50.0)
    >>> vx = 0.01 * np.exp(-0.02 * x) * np.exp(-(x - 0.9 * time[:, None]) ** 2 / 4.5)
    >>> t_peak, v_peak = arrivals(time, vx)
    >>> bool(np.isnan(t_peak[0]))  # bin 0 peaks at the first report
    True
    >>> bool(np.allclose(t_peak[1:], x[1:] / 0.9, atol=1e-4))
    True
    >>> bool(np.allclose(v_peak[1:], 0.01 * np.exp(-0.02 * x[1:]), rtol=1e-5))
    True
    """
    time = np.asarray(time, float)
    vx = np.asarray(vx, float)
    if vx.ndim != 2 or vx.shape[0] != time.size:
        raise ValueError(f"vx must have shape ({time.size}, n_bins), got {vx.shape}")
    if time.size < 3:
        raise ValueError("empty profile: need at least 3 reports")
    filled = np.nan_to_num(vx, nan=-np.inf)
    k = np.argmax(filled, axis=0)
    t_peak = np.full(vx.shape[1], np.nan)
    v_peak = np.full(vx.shape[1], np.nan)
    ok = (k > 0) & (k < time.size - 1) & np.isfinite(filled.max(axis=0))
    cols = np.flatnonzero(ok)
    y0, y1, y2 = (vx[k[cols] + d, cols] for d in (-1, 0, 1))
    curvature = y0 - 2 * y1 + y2
    shift = np.where(curvature < 0, 0.5 * (y0 - y2) / np.where(curvature < 0, curvature, 1), 0)
    step = time[1] - time[0]
    t_peak[cols] = time[k[cols]] + shift * step
    v_peak[cols] = y1 - 0.25 * (y0 - y2) * shift
    return t_peak, v_peak
