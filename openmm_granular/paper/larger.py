"""The larger-size studies: what the paper's sizes leave open (``python -m openmm_granular.paper.larger``).

Three questions, each limited by the size of the system or the length of the record at the
paper's sizes, and the study that answers each (the runs' specs in ``protocols/larger/``):

- **the strong-disorder exponent far from the impact**: the Fig. 2b protocol on lattices 4×
  longer (``fig2b_long.toml``); :func:`decay_far` gives, per ε, the local decay exponent
  r(n) of the amplitude A ∝ n^{-r} and the local shock-time exponent β(n) of t_f ∝ n^β over
  sliding windows of n (:func:`~openmm_granular.analysis.local.ensemble_local_exponents`),
  beside the protocol's own fit over its power-law range;
- **the jammed exponent**: the Fig. 2c protocol over eight packings
  (``fig2c_ensemble.toml``) and in one box 4× longer (``fig2c_long.toml``), the same way;
- **sound damping at small k**: fluctuating states recorded 4× longer
  (``sound_damping.toml``, a sweep); :func:`sound_damping` measures Γ_L(k) over the
  packings in time (damped oscillations of C_l(k, t)) and in frequency (mean Welch spectra
  at several segment lengths) (:mod:`~openmm_granular.analysis.damping`), and the local
  slope d ln Γ / d ln k beside 3/2 (KPZ), 5/3 (mode coupling), 2 (hydrodynamics) and
  2 − 1/(2 ln(1/(k a))) (k² √ln(1/(k a)), two-dimensional long-time tails; a = 1 σ drawn).

Every local exponent carries its fit error (of the ensemble's mean curve), its ensemble
error (the standard error over seeds or packings) and its fit-range systematic (half the
difference between the exponents of the window's two halves); the ``error`` column is the
three in quadrature (the fit and ensemble errors as their larger, as the decay studies do).

:func:`main` reads the protocols' and the sweep's outputs (nothing is rerun) and writes
``larger.json``, CSV tables and figures into one folder.  Reduced units: σ, m, K, τ.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from ..analysis.local import ensemble_local_exponents

__all__ = ["decay_far", "sound_damping", "main", "REFERENCE_SLOPES"]

#: Half-width exponents Γ_L ∝ k^z drawn beside the local slope.
REFERENCE_SLOPES = {"KPZ 3/2": 1.5, "mode coupling 5/3": 5.0 / 3.0, "hydrodynamics 2": 2.0}
#: Window of the local exponents against n: x_max/x_min, stepped by its square root.
WIDTH = 2.0
#: Window of the local slope of Γ_L(k): k = 2πn/L_x is linear in n, so a window must span
#: a factor 3 to hold three wavenumbers at the smallest k (n = 1, 2, 3).
K_WIDTH = 3.0


def _local(x, curves, *, growth=False, width=WIDTH):
    """Ensemble local exponents with the fit-range systematic of each window (its halves)."""
    from ..analysis.local import local_exponents

    full = ensemble_local_exponents(x, curves, width=width, growth=growth)
    fit = local_exponents(x, np.nanmean(curves, axis=0), width=width, growth=growth)
    half = local_exponents(x, np.nanmean(curves, axis=0), width=np.sqrt(width),
                           step=np.sqrt(width), growth=growth,
                           x_range=(full.x_range[0, 0], x.max()))
    systematic = np.full(full.centre.size, np.nan)
    pairs = min(full.centre.size, half.centre.size - 1)
    systematic[:pairs] = np.abs(half.value[1:pairs + 1] - half.value[:pairs]) / 2
    error = np.hypot(full.error, np.nan_to_num(systematic))  # max(fit, seeds) ⊕ range
    return dict(centre=full.centre, value=full.value, fit_error=fit.error,
                ensemble_error=full.spread, systematic=systematic, error=error,
                members=full.members, x_range=full.x_range)


def _profiles(case, skip):
    """Per-seed amplitude and arrival time on the first seed's grid (as run_case averages)."""
    from ..analysis.attenuation import profile_of_run
    from ..analysis.ensemble import on_grid
    from ..engine.lattices import grain_spacing
    from ..engine.runfile import load_run

    profiles = []
    for path in case["runs"]:
        run = load_run(path, streams=["bins", "packing"])
        profiles.append(profile_of_run(run, spacing=grain_spacing(run["packing"]), skip=skip))
    first = profiles[0]
    grid = first.distance[first.usable]
    amplitude = np.array([on_grid(p.distance[p.usable], p.amplitude[p.usable], grid)
                          for p in profiles])
    arrival = np.array([on_grid(p.distance[p.usable], p.arrival[p.usable], grid)
                        for p in profiles])
    keep = np.all(np.isfinite(amplitude), axis=0) & (grid > 0)
    return grid[keep], amplitude[:, keep], arrival[:, keep]


def decay_far(summary_path):
    """Local decay and shock-time exponents against distance, per case of a Fig. 2 summary.

    Parameters
    ----------
    summary_path : str or Path
        The JSON a Fig. 2 protocol wrote (``fig2b.json``, ``fig2c.json``): its cases name
        their run files.

    Returns
    -------
    list of dict
        Per case: ``label``, ``parameters``, ``seeds``, the protocol's own ``power`` and
        ``shock_time`` fits (value, error and its parts, range), ``grid`` (grains
        travelled), the mean ``amplitude`` (U_p) and ``arrival`` (τ), and ``local_r``,
        ``local_beta`` (:func:`_local`: centre, value, fit_error, ensemble_error,
        systematic, error, per-seed members, x_range).
    """
    summary = json.loads(Path(summary_path).read_text())
    skip = tuple(summary["parameters"]["skip"])
    out = []
    for case in summary["cases"]:
        grid, amplitude, arrival = _profiles(case, skip)
        u = case["parameters"]["impact_speed"]
        out.append(dict(
            label=case["label"], parameters=case["parameters"],
            seeds=case["parameters"]["seeds"], n=case["parameters"]["n"],
            power=case["fits"]["power"], shock_time=case["fits"]["shock_time"],
            model=case["model"], crossover=case["crossover"],
            max_overlap=case["max_overlap"], energy_drift=case["energy_drift"],
            grid=grid, amplitude=amplitude.mean(axis=0) / u, arrival=arrival.mean(axis=0),
            local_r=_local(grid, amplitude), local_beta=_local(grid, arrival, growth=True)))
    return out


def _fluid_records(folder):
    """j_l(k, t) after the disintegration of every complete run of a fluid sweep's store."""
    from ..analysis.fluid import disintegration_time
    from ..analysis.spectra import longitudinal
    from ..engine.runfile import load_run

    paths = sorted(p for p in (Path(folder) / "store" / "run").glob("*.h5")
                   if not p.name.endswith(".partial.h5"))
    if len(paths) < 3:
        raise ValueError(f"{folder}: {len(paths)} complete runs; the ensemble needs >= 3")
    records, steps, ks, names = [], [], [], []
    for path in paths:
        run = load_run(path, streams=["bins", "currents"])
        b, cur = run["bins"], run["currents"]
        start = disintegration_time(b["time"], b["vx"])
        on = cur["time"] >= start
        records.append(longitudinal(cur["j"][on]))
        steps.append(float(np.mean(np.diff(cur["time"]))))
        ks.append(np.asarray(cur["k"], float))
        names.append(path.name)
    shortest = min(r.shape[0] for r in records)
    return [r[:shortest] for r in records], np.array(steps), np.array(ks), names


def _slopes(damping):
    """Local slope d ln Γ / d ln k of a Damping's resolved rates (windows of k × 3)."""
    use = damping.resolved & np.isfinite(damping.rate) & (damping.rate > 0)
    if use.sum() < 4:
        return None
    from ..analysis.local import local_exponents

    k, rate, error = damping.k[use], damping.rate[use], damping.rate_error[use]
    local = local_exponents(k, rate, growth=True, width=K_WIDTH, min_points=3,
                            y_error=error if np.all(np.isfinite(error) & (error > 0)) else None)
    out = dict(centre=local.centre, value=local.value, error=local.error,
               x_range=local.x_range, n_points=local.n_points)
    first = np.flatnonzero(np.isfinite(local.value))
    if first.size:
        out["smallest_k"] = _compare(float(local.value[first[0]]), float(local.error[first[0]]),
                                     float(local.centre[first[0]]))
    return out


def _compare(slope, error, k):
    """How far a local slope at k lies from each reference, in its errors; which it favours.

    ``favoured`` is the closest reference, or "cannot tell" where another lies within
    2 errors of the slope as well (or none does).
    """
    references = dict(REFERENCE_SLOPES)
    references["k²√ln(1/k), a = 1 σ"] = 2.0 - 1.0 / (2.0 * math.log(1.0 / k))
    sigmas = {name: (slope - z) / error for name, z in references.items()}
    within = sorted((name for name in sigmas if abs(sigmas[name]) <= 2.0),
                    key=lambda name: abs(sigmas[name]))
    favoured = within[0] if len(within) == 1 else "cannot tell"
    return dict(k=k, slope=slope, error=error, references=references, sigmas=sigmas,
                within_two_errors=within, favoured=favoured)


def sound_damping(folder, *, segments=(2048, 8192, 16384), span=3.0, k_max=0.65):
    """Γ_L(k) of a fluid sweep's packings in time and in frequency, and its local slope.

    Parameters
    ----------
    folder : str or Path
        The sweep's ``out`` folder (its ``store/run`` holds the run files).
    segments : tuple of int
        Welch segment lengths (reports) of the frequency-domain estimates.
    span : float
        The time-domain fits end at ``span``/Γ.
    k_max : float
        Largest k analysed, in 1/σ (the sound regime and a little beyond).

    Returns
    -------
    dict
        ``runs`` (file names), ``record`` (τ after the disintegration, the shortest),
        ``dt`` (τ between reports, per run), ``k`` (mean, 1/σ) and ``k_spread`` (relative
        standard deviation of L_x between packings), ``time`` and ``frequency``
        (segment → Damping as a dict), with their ``slopes`` (local d ln Γ/d ln k).
    """
    from ..analysis.damping import damping_in_frequency, damping_in_time

    records, steps, ks, names = _fluid_records(folder)
    keep = ks[0] <= k_max
    k = ks[:, keep].mean(axis=0)
    stretch = ks[:, 0] / k[0]
    records = [r[:, keep] for r in records]
    length = records[0].shape[0] * float(np.min(steps))
    out = dict(runs=names, record=length, dt=steps.tolist(), k=k,
               k_spread=float(np.std(stretch, ddof=1)), stretch=stretch.tolist())
    in_time = damping_in_time(k, records, steps, stretch=stretch, span=span)
    out["time"] = dict(in_time.as_dict(), slopes=_slopes(in_time))
    out["frequency"] = {}
    for segment in segments:
        if segment > records[0].shape[0]:
            continue
        d = damping_in_frequency(k, records, steps, segment=segment, stretch=stretch)
        out["frequency"][int(segment)] = dict(d.as_dict(), slopes=_slopes(d))
    return out


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def _write_local(path, studies):
    """One CSV of every local exponent: study, case, quantity, window and its errors."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["study", "case", "quantity", "n_centre", "n_min", "n_max", "value",
                    "fit_error", "ensemble_error", "systematic", "error", "members"])
        for study, cases in studies.items():
            for case in cases:
                for name in ("local_r", "local_beta"):
                    q = case[name]
                    for i, c in enumerate(q["centre"]):
                        w.writerow([study, case["label"], name[6:], f"{c:.1f}",
                                    f"{q['x_range'][i][0]:.1f}", f"{q['x_range'][i][1]:.1f}"]
                                   + [f"{q[e][i]:.4f}" for e in ("value", "fit_error",
                                                                  "ensemble_error",
                                                                  "systematic", "error")]
                                   + [int(np.sum(np.isfinite(np.asarray(q["members"])[:, i])))
                                      if len(q["members"]) else 1])


def _write_damping(path, sound):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        methods = [("time", sound["time"])] + [(f"welch{s}", d) for s, d in
                                               sound["frequency"].items()]
        w.writerow(["k"] + [f"{m}_{q}" for m, _ in methods
                            for q in ("omega", "rate", "rate_error", "resolved")])
        for i, k in enumerate(sound["k"]):
            w.writerow([f"{k:.5f}"] + [v for _, d in methods for v in (
                f"{d['omega'][i]:.5g}", f"{d['rate'][i]:.5g}", f"{d['rate_error'][i]:.3g}",
                int(bool(d["resolved"][i])))])


def _plain_log_axis(ax):
    """A log x axis labelled in plain numbers (no overlapping minor-tick labels)."""
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _decay_figure(path, studies):
    from .figures import pyplot, save

    plt = pyplot()
    cases = [(s, c) for s, cs in studies.items() for c in cs]
    fig, axes = plt.subplots(len(cases), 2, figsize=(10, 3.0 * len(cases)), squeeze=False)
    for (left, right), (study, case) in zip(axes, cases):
        for ax, name, ref, words in ((left, "local_r", 0.5, "r: A ∝ n^{-r}"),
                                     (right, "local_beta", 1.1, "β: t_f ∝ n^{β}")):
            q = case[name]
            ax.errorbar(q["centre"], q["value"], yerr=q["error"], fmt="o-", color="k",
                        ms=3, capsize=2, label="ensemble mean (error: fit ⊕ seeds ⊕ range)")
            for m in np.asarray(q["members"]):
                ax.plot(q["centre"], m, "-", color="0.7", lw=0.7)
            ax.axhline(ref, color="r", lw=1, label=f"paper / shock theory {ref:g}")
            _plain_log_axis(ax)
            ax.set_xlabel("n, grains travelled (window centre; windows × 2)")
            ax.set_ylabel(f"local {words}")
            ax.set_title(f"{study}: {case['label']}, N = {case['n']}, "
                         f"{len(case['seeds'])} seed(s)", fontsize=8)
        left.legend(fontsize=7)
    save(fig, path)


def _damping_figure(path, sound):
    from .figures import pyplot, save

    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    methods = [("time", sound["time"], "k", "o")] + [
        (f"Welch {s}", d, f"C{i}", "s") for i, (s, d) in enumerate(sound["frequency"].items())]
    for label, d, color, marker in methods:
        k, rate, err = (np.asarray(d[q], float) for q in ("k", "rate", "rate_error"))
        ok = np.asarray(d["resolved"], bool)
        left.errorbar(k[ok], rate[ok], yerr=err[ok], fmt=marker, color=color, ms=4,
                      capsize=2, mfc="none" if label != "time" else color,
                      label=f"{label} (Δω = {d['resolution']:.2g}/τ)" if label != "time"
                      else "time domain, C_l(k, t)")
        s = d.get("slopes")
        if s:
            right.errorbar(s["centre"], s["value"], yerr=s["error"], fmt=marker + "-",
                           color=color, ms=4, capsize=2, mfc="none" if label != "time"
                           else color, label=label)
    k = np.asarray(sound["k"], float)
    for (name, z), style in zip(REFERENCE_SLOPES.items(), ("--", "-.", ":")):
        anchor = np.nanmedian(np.asarray(sound["time"]["rate"], float) / k ** z)
        left.plot(k, anchor * k ** z, style, color="0.4", lw=1, label=f"∝ k^{z:.3g}")
        right.axhline(z, ls=style, color="0.4", lw=1, label=name)
    grid = np.geomspace(k.min(), k.max(), 50)
    right.plot(grid, 2 - 1 / (2 * np.log(1 / grid)), color="m", lw=1,
               label="k²√ln(1/k): 2 − 1/(2 ln(1/k)), a = 1 σ")
    left.set(yscale="log", xlabel="k (1/σ)", ylabel="Γ_L (1/τ), HWHM")
    _plain_log_axis(left)
    _plain_log_axis(right)
    right.set(xlabel="k (1/σ), window centre (windows × 3)",
              ylabel="local slope d ln Γ_L / d ln k", ylim=(0.8, 2.6))
    left.legend(fontsize=7)
    right.legend(fontsize=7)
    fig.suptitle(f"sound damping over {len(sound['runs'])} packings, records of "
                 f"{sound['record']:.0f} τ", fontsize=9)
    save(fig, path)


def main(argv=None):
    """The command line: read the studies' outputs, write tables, figures and larger.json."""
    p = argparse.ArgumentParser(prog="python -m openmm_granular.paper.larger",
                                description=__doc__.splitlines()[0])
    p.add_argument("--fig2b", type=Path, help="fig2b.json of the 1600-layer protocol run")
    p.add_argument("--fig2c", type=Path, nargs="*", default=[],
                   help="fig2c.json of the jammed runs (the ensemble, the long box)")
    p.add_argument("--sound", type=Path, help="the sound-damping sweep's out folder")
    p.add_argument("--out", type=Path, required=True, help="folder for tables and figures")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    record, studies = {}, {}
    if args.fig2b:
        studies["fig2b"] = decay_far(args.fig2b)
    for i, path in enumerate(args.fig2c):
        studies[f"fig2c-{path.parent.name}"] = decay_far(path)
    if studies:
        _write_local(args.out / "local_exponents.csv", studies)
        _decay_figure(args.out / "local_exponents.png", studies)
        record["decay"] = {s: [{k: v for k, v in c.items() if k not in ("grid",)}
                               for c in cs] for s, cs in studies.items()}
    if args.sound:
        sound = sound_damping(args.sound)
        _write_damping(args.out / "sound_damping.csv", sound)
        _damping_figure(args.out / "sound_damping.png", sound)
        record["sound_damping"] = sound
    (args.out / "larger.json").write_text(json.dumps(_plain(record), indent=1))
    print(f"-> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
