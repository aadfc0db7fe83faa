"""Sound damping at small k over packings (protocol ``sound_damping``, a larger-size study).

The Fig. 3 runs resolve Γ_L(k) only down to k ≈ 0.25 σ⁻¹: below, the peaks are narrower
than their spectra's resolution 2π/(segment Δt).  This protocol records the fluctuating
state at E_SW = ``energy_factor`` × E_PC of ``seeds`` packings (a fluid sweep,
:mod:`~openmm_granular.workflow.sweep`, exactly the runs of the Fig. 3 ensemble but
``duration`` long) and measures Γ_L(k) over them
(:mod:`~openmm_granular.analysis.damping`):

- in time: the damped oscillation a e^{-Γt}(cos ωt + b sin ωt) fitted to the mean current
  correlation C_l(k, t), which needs a record of a few 1/Γ rather than many 2π/Γ;
- in frequency: Lorentzians fitted to the mean Welch spectrum, at each of ``segments``;

both with jackknife errors over the packings (each packing's lags or frequencies scaled by
its k_i/k̄, so that boxes of slightly different L_x are averaged at one phase).  Then the
local slope d ln Γ_L / d ln k over windows of k × 3 (:mod:`~openmm_granular.analysis.local`),
beside KPZ's 3/2, mode coupling's 5/3, hydrodynamics' 2 and k²√ln(1/(k a)) (two-
dimensional long-time tails; a = 1 σ drawn): :func:`compare` says which the smallest-k
window favours, or that it cannot tell.

It is not among the protocols ``reproduce`` runs by default (hours on 2 cores at the
default size): ``openmm-granular run sound_damping [--quick] --out DIR``, or
``reproduce --only sound_damping``; its summary under ``reproduce``'s folder joins the
report.  Outputs: ``<stem>.json`` (every number, the claims read it), ``<stem>.png``
(Γ_L(k) and the local slope), ``<stem>.csv`` (Γ_L and ω per k and method), and the sweep's
own ``index.csv`` / ``ensemble.csv`` and store.

Reduced units: σ, m, K, τ; k in 1/σ, ω and Γ in 1/τ.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from . import protocol

__all__ = ["KEYS", "REFERENCE_SLOPES", "K_WIDTH", "load", "sweep_spec", "records", "analyse",
           "compare", "summarise", "main"]

#: Keys (and types) of the ``[run]`` table.
KEYS = dict(n=int, pressure=float, aspect=float, force_tolerance=float, seeds=int,
            energy_factor=float, duration=float, n_max=int, k_max=float, segments=list,
            span=float, workers=int, platform=str)
#: Half-width exponents Γ_L ∝ k^z drawn beside the local slope.
REFERENCE_SLOPES = {"KPZ 3/2": 1.5, "mode coupling 5/3": 5.0 / 3.0, "hydrodynamics 2": 2.0}
#: Window of the local slope: k = 2πn/L_x is linear in n, so a window must span a factor 3
#: to hold three wavenumbers at the smallest k (n = 1, 2, 3).
K_WIDTH = 3.0


def _check(p, path):
    def bad(key, allowed):
        raise ValueError(f"{path}: key {key!r} = {p[key]!r} must be {allowed}")

    if p["seeds"] < 3:
        bad("seeds", "an integer >= 3 (jackknife errors over packings)")
    if not p["duration"] > 0:
        bad("duration", "> 0 τ")
    if not 0 < p["energy_factor"] <= 10:
        bad("energy_factor", "in (0, 10] (E_SW / E_PC)")
    if not p["segments"] or not all(isinstance(s, int) and s >= 64 for s in p["segments"]):
        bad("segments", "a non-empty list of Welch segment lengths >= 64 reports")
    if not p["span"] > 0:
        bad("span", "> 0 (the time-domain fits end at span/Γ)")
    if p["workers"] < 1:
        bad("workers", "an integer >= 1 (Dask worker processes)")
    return p


def load(path, *, quick=False):
    """The checked ``[run]`` table of a sound-damping parameter file."""
    return _check(protocol.load_parameters(path, KEYS, table="run", quick=quick), path)


def sweep_spec(p, out):
    """The fluid sweep (:mod:`~openmm_granular.workflow.sweep`) of a ``[run]`` table."""
    base = dict(task="fluid", n=p["n"], pressure=p["pressure"], aspect=p["aspect"],
                force_tolerance=p["force_tolerance"], duration=p["duration"],
                n_max=p["n_max"], segment=max(p["segments"]), k_max=p["k_max"], threads=1,
                platform=p["platform"])
    return dict(sweep=dict(out=str(out), seeds=list(range(p["seeds"]))), base=base,
                vary=dict(energy_factor=[p["energy_factor"]]))


def records(paths):
    """j_l(k, t) after the disintegration of each fluid run, cut to the shortest.

    Parameters
    ----------
    paths : sequence of str or Path
        Run files of fluctuating states (the ``currents`` and ``bins`` streams).

    Returns
    -------
    records : list of ndarray, shape (n_t, n_k)
        In σ/τ.
    steps : ndarray, shape (n_runs,)
        Time between current reports, in τ.
    k : ndarray, shape (n_runs, n_k)
        Each run's wavenumbers, in 1/σ.
    """
    from ..analysis.fluid import disintegration_time
    from ..analysis.spectra import longitudinal
    from ..engine.runfile.reader import load_run

    out, steps, ks = [], [], []
    for path in paths:
        run = load_run(path, streams=["bins", "currents"])
        b, cur = run["bins"], run["currents"]
        on = cur["time"] >= disintegration_time(b["time"], b["vx"])
        out.append(longitudinal(cur["j"][on]))
        steps.append(float(np.mean(np.diff(cur["time"]))))
        ks.append(np.asarray(cur["k"], float))
    shortest = min(r.shape[0] for r in out)
    return [r[:shortest] for r in out], np.array(steps), np.array(ks)


def compare(slope, error, k):
    """How far a local slope at k lies from each reference, in its errors; which it favours.

    Parameters
    ----------
    slope, error : float
        d ln Γ / d ln k and its error (dimensionless).
    k : float
        Where (the window's centre), in 1/σ: the k²√ln(1/(k a)) reference's local slope
        2 − 1/(2 ln(1/(k a))) depends on it (a = 1 σ).

    Returns
    -------
    dict
        ``references`` (name → slope), ``sigmas`` (name → (slope − ref)/error),
        ``within_two_errors`` (names, closest first) and ``favoured``: the one reference
        within 2 errors, "cannot tell" when several are, or "none within 2 errors"
        (naming the closest).

    Examples
    --------
    >>> from openmm_granular.paper.sound_damping import compare
    >>> compare(1.52, 0.05, 0.1)["favoured"]
    'KPZ 3/2'
    >>> compare(1.6, 0.2, 0.1)["favoured"]
    'cannot tell'
    >>> compare(1.2, 0.01, 0.1)["favoured"]
    'none within 2 errors (closest: KPZ 3/2)'
    """
    references = dict(REFERENCE_SLOPES)
    references["k²√ln(1/k), a = 1 σ"] = 2.0 - 1.0 / (2.0 * math.log(1.0 / k))
    sigmas = {name: (slope - z) / error for name, z in references.items()}
    within = sorted((name for name in sigmas if abs(sigmas[name]) <= 2.0),
                    key=lambda name: abs(sigmas[name]))
    closest = min(sigmas, key=lambda name: abs(sigmas[name]))
    favoured = (within[0] if len(within) == 1 else
                "cannot tell" if within else f"none within 2 errors (closest: {closest})")
    return dict(k=k, slope=slope, error=error, references=references, sigmas=sigmas,
                within_two_errors=within, favoured=favoured)


def _slopes(damping, systematic):
    """Local slope d ln Γ / d ln k of a Damping's resolved rates (windows of k × 3).

    Each Γ is weighted by its jackknife error and its ``systematic`` in quadrature.
    """
    from ..analysis.local import local_exponents

    use = damping.resolved & np.isfinite(damping.rate) & (damping.rate > 0)
    if use.sum() < 3:
        return None
    k, rate = damping.k[use], damping.rate[use]
    error = np.hypot(damping.rate_error[use], np.nan_to_num(systematic[use]))
    local = local_exponents(k, rate, growth=True, width=K_WIDTH, min_points=3,
                            y_error=error if np.all(np.isfinite(error) & (error > 0)) else None)
    out = dict(centre=local.centre, value=local.value, error=local.error,
               x_range=local.x_range, n_points=local.n_points)
    first = np.flatnonzero(np.isfinite(local.value) & np.isfinite(local.error))
    if first.size:
        i = first[0]
        out["smallest_k"] = compare(float(local.value[i]), float(local.error[i]),
                                    float(local.centre[i]))
    return out


def _systematic(primary, others):
    """The largest change of Γ(k) between a Damping and its variants (NaN: none resolved)."""
    out = np.full(primary.k.size, np.nan)
    for o in others:
        change = np.where(o.resolved & primary.resolved, np.abs(o.rate - primary.rate), np.nan)
        out = np.where(np.isnan(out) | (change > out), change, out)
    return out


def analyse(paths, *, segments=(2048, 8192, 16384), span=2.0, k_max=0.65):
    """Γ_L(k) of an ensemble of fluid runs, in time and in frequency, and its local slope.

    Parameters
    ----------
    paths : sequence of str or Path
        One run file per packing (at least 3).
    segments : sequence of int
        Welch segment lengths (reports) of the frequency-domain estimates (those longer
        than the records are left out).
    span : float
        Dimensionless: the time-domain fits end at ``span``/Γ; the fit-range systematic of
        Γ is its largest change at 0.75 and 1.5 times ``span`` (a measured C_l(k, t) is not
        one exponential: it falls faster at first).
    k_max : float
        Largest k analysed, in 1/σ (the sound regime and a little beyond).

    Returns
    -------
    dict
        ``runs`` (paths), ``record`` (τ after the disintegration, the shortest), ``dt``
        (τ between reports, per run), ``k`` (mean, 1/σ), ``k_spread`` (the relative s.d.
        of L_x between packings) and ``stretch`` (k_i/k̄), ``time`` and ``frequency``
        (segment → :class:`~openmm_granular.analysis.damping.Damping` as a dict), each with
        ``rate_systematic`` (1/τ: time, the span's; frequency, the change to the longest
        of the other segments) and ``slopes`` (local
        d ln Γ/d ln k, weighted by both errors, and ``smallest_k``: :func:`compare`).
    """
    from ..analysis.damping import damping_in_frequency, damping_in_time

    paths = [str(p) for p in paths]
    if len(paths) < 3:
        raise ValueError(f"{len(paths)} runs; the jackknife over packings needs >= 3")
    recs, steps, ks = records(paths)
    keep = ks[0] <= k_max
    k = ks[:, keep].mean(axis=0)
    stretch = ks[:, 0] / k[0]
    recs = [r[:, keep] for r in recs]
    out = dict(runs=paths, record=recs[0].shape[0] * float(np.min(steps)), dt=steps, k=k,
               k_spread=float(np.std(stretch, ddof=1)), stretch=stretch)
    in_time, *spans = (damping_in_time(k, recs, steps, stretch=stretch, span=f * span)
                       for f in (1.0, 0.75, 1.5))
    sys_time = _systematic(in_time, spans)
    out["time"] = dict(in_time.as_dict(), rate_systematic=sys_time, span=span,
                       slopes=_slopes(in_time, sys_time))
    usable = [int(s) for s in segments if s <= recs[0].shape[0]]
    spectra = {s: damping_in_frequency(k, recs, steps, segment=s, stretch=stretch)
               for s in usable}
    out["frequency"] = {}
    for s, d in spectra.items():
        others = [spectra[o] for o in usable if o != s][-1:] if len(usable) > 1 else []
        sys_freq = _systematic(d, others)
        out["frequency"][s] = dict(d.as_dict(), rate_systematic=sys_freq,
                                   slopes=_slopes(d, sys_freq))
    return out


def _table(path, result):
    methods = [("time", result["time"])] + [(f"welch{s}", d) for s, d in
                                            result["frequency"].items()]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["k"] + [f"{m}_{q}" for m, _ in methods for q in (
            "omega", "rate", "rate_error", "rate_systematic", "resolved")])
        for i, k in enumerate(result["k"]):
            w.writerow([f"{k:.5f}"] + [v for _, d in methods for v in (
                f"{d['omega'][i]:.5g}", f"{d['rate'][i]:.5g}", f"{d['rate_error'][i]:.3g}",
                f"{d['rate_systematic'][i]:.3g}", int(bool(d["resolved"][i])))])


def _figure(path, result):
    from .figures import plain_log_axis, pyplot, save

    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    methods = [("time", result["time"], "k", "o")] + [
        (f"Welch {s}", d, f"C{i}", "s") for i, (s, d) in enumerate(result["frequency"].items())]
    for label, d, color, marker in methods:
        k, rate, err, sys = (np.asarray(d[q], float) for q in ("k", "rate", "rate_error",
                                                               "rate_systematic"))
        err = np.hypot(err, np.nan_to_num(sys))  # jackknife ⊕ fit range
        ok = np.asarray(d["resolved"], bool)
        fill = color if label == "time" else "none"
        left.errorbar(k[ok], rate[ok], yerr=err[ok], fmt=marker, color=color, ms=4,
                      capsize=2, mfc=fill, label="time domain, C_l(k, t)" if label == "time"
                      else f"{label} (Δω = {d['resolution']:.2g}/τ)")
        s = d.get("slopes")
        if s:
            right.errorbar(s["centre"], s["value"], yerr=s["error"], fmt=marker + "-",
                           color=color, ms=4, capsize=2, mfc=fill, label=label)
    k = np.asarray(result["k"], float)
    rates = np.asarray(result["time"]["rate"], float)
    for (name, z), style in zip(REFERENCE_SLOPES.items(), ("--", "-.", ":")):
        anchor = np.nanmedian(rates / k ** z)
        left.plot(k, anchor * k ** z, style, color="0.4", lw=1, label=f"∝ k^{z:.3g}")
        right.axhline(z, ls=style, color="0.4", lw=1, label=name)
    grid = np.geomspace(k.min(), min(k.max(), 0.5), 50)  # ln(1/(k a)) > 0.7: a tail law
    if grid[0] < grid[-1]:
        right.plot(grid, 2 - 1 / (2 * np.log(1 / grid)), color="m", lw=1,
                   label="k²√ln(1/k): 2 − 1/(2 ln(1/k)), a = 1 σ (k ≤ 0.5)")
    left.set(yscale="log", xlabel="k (1/σ)", ylabel="Γ_L (1/τ), half-width")
    plain_log_axis(left)
    plain_log_axis(right)
    right.set(xlabel="k (1/σ), window centre (windows × 3)",
              ylabel="local slope d ln Γ_L / d ln k", ylim=(0.8, 2.6))
    left.legend(fontsize=9)
    right.legend(fontsize=9, loc="lower right")  # the small-k points sit upper left
    fig.suptitle(f"sound damping over {len(result['runs'])} packings, records of "
                 f"{result['record']:.0f} τ (resolved points only)", fontsize=9)
    save(fig, path)


def _measured(result):
    """The claims' numbers: the smallest-k slope in time, and in the finest spectrum."""
    out = {}
    for name, d in [("time", result["time"])] + [
            ("frequency", d) for _, d in sorted(result["frequency"].items())[-1:]]:
        s = (d.get("slopes") or {}).get("smallest_k")
        if s:
            out[name] = dict(s, records=d["records"], resolution=d["resolution"])
    return out


def summarise(paths, p, out, *, name="sound_damping", quick=False, config=None):
    """Analyse the runs, write ``<stem>.json``, ``.png`` and ``.csv``; the summary.

    Parameters
    ----------
    paths : sequence of str or Path
        One fluid run file per packing (the sweep's, or any made the same way).
    p : dict
        The ``[run]`` table they were made with (:func:`load`), recorded in the summary.
    out : str or Path
        Where to write.
    name : str
        The protocol (the stem of the files).
    quick : bool
        Recorded, and appended to the stem.
    config : str or Path, optional
        The parameter file ``p`` came from (default: the packaged one).
    """
    from .. import __version__
    from .registry import config_path

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result = analyse(paths, segments=p["segments"], span=p["span"], k_max=p["k_max"])
    stem = protocol.output_name(name, quick)
    _table(out / f"{stem}.csv", result)
    _figure(out / f"{stem}.png", result)
    measured = _measured(result)
    for key, m in measured.items():
        print(f"{key}: local slope {m['slope']:.3f} ± {m['error']:.3f} at k = {m['k']:.3g}/σ "
              f"({m['records']} packings): favours {m['favoured']}")
    summary = dict(protocol=name, quick=quick, version=__version__, parameters=p,
                   units=dict(k="1/sigma", rate="1/tau", omega="1/tau", record="tau"),
                   measured=measured, result=result)
    path = protocol.write_summary(out / f"{stem}.json", summary,
                                  config=config or config_path(name))
    print(f"-> {path}, {out / stem}.png, {out / stem}.csv")
    return summary


def main(name, argv=None):
    """The command line: the sweep (resumed where it stopped), then :func:`summarise`."""
    from ..workflow.sweep import sweep

    args = protocol.parser(name).parse_args(argv)
    p = load(args.config, quick=args.quick)
    rows = sweep(sweep_spec(p, Path(args.out).resolve()), workers=p["workers"],
                 progress=not args.no_progress)
    paths = [r["path"] for r in rows if r["status"] != "failed"]
    summarise(paths, p, args.out, name=name, quick=args.quick, config=args.config)
    return 0
