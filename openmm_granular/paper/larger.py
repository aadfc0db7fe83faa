"""The larger-size studies' local exponents (``python -m openmm_granular.paper.larger``).

Three questions the paper's sizes leave open, each limited by the size of the system or
the length of the record, and the study that answers each (specs in ``protocols/larger/``):

- **the strong-disorder exponent far from the impact**: the Fig. 2b protocol on lattices 4×
  longer (``fig2b_long.toml``); :func:`decay_far` gives, per ε, the local decay exponent
  r(n) of the amplitude A ∝ n^{-r} and the local shock-time exponent β(n) of t_f ∝ n^β over
  sliding windows of n (:func:`~openmm_granular.analysis.local.ensemble_local_exponents`),
  beside the protocol's own fit over its power-law range;
- **the jammed exponent**: the Fig. 2c protocol over eight packings
  (``fig2c_ensemble.toml``) and in one box 4× longer (``fig2c_long.toml``), the same way;
- **sound damping at small k**: the ``sound_damping`` protocol
  (:mod:`~openmm_granular.paper.sound_damping`: a fluid sweep and its analysis);
  ``--sound`` here summarises a sweep already run (its ``index.csv``) the same way.

Every local exponent carries its fit error (of the ensemble's mean curve), its ensemble
error (the standard error over seeds or packings) and its fit-range systematic (half the
difference between the exponents of the window's two halves); the ``error`` column is the
three in quadrature (the fit and ensemble errors as their larger, as the decay studies do).

:func:`main` reads the protocols' outputs (nothing is rerun) and writes
``local_exponents.csv``, ``local_exponents.png`` and ``larger.json`` into one folder.
Reduced units: σ, m, K, τ.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from ..analysis.local import ensemble_local_exponents, local_exponents
from .protocol import plain

__all__ = ["decay_far", "decay_runs", "main", "WIDTH"]

#: Window of the local exponents against n: x_max/x_min, stepped by its square root.
WIDTH = 2.0


def _local(x, curves, *, growth=False, width=WIDTH):
    """Ensemble local exponents with the fit-range systematic of each window (its halves)."""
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
    from ..engine.model.lattices import grain_spacing
    from ..engine.runfile.reader import load_run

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
        Per case: ``label``, ``parameters``, ``seeds``, the protocol's own
        ``exponential``, ``power`` and ``shock_time`` fits (value, error and its parts,
        range), ``grid`` (grains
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
            exponential=case["fits"]["exponential"], power=case["fits"]["power"],
            shock_time=case["fits"]["shock_time"],
            model=case["model"], crossover=case["crossover"],
            max_overlap=case["max_overlap"], energy_drift=case["energy_drift"],
            grid=grid, amplitude=amplitude.mean(axis=0) / u, arrival=arrival.mean(axis=0),
            local_r=_local(grid, amplitude), local_beta=_local(grid, arrival, growth=True)))
    return out


def decay_runs(label, paths, *, skip=(10.0, 20.0), impact_speed=0.01):
    """:func:`decay_far` of run files that have no protocol summary (a study cut short).

    The regimes and their fits are those of
    :func:`~openmm_granular.analysis.attenuation.analyse` on the ensemble's mean curve
    (automatic ranges), with the fit's own error: without the summary's seed and
    fit-range parts.

    Parameters
    ----------
    label : str
        Names the case.
    paths : sequence of str or Path
        One impulse run file per seed, of one packing recipe (a partial file too: its
        reports up to where it stopped).
    skip : tuple of float
        Grains left out at the start and at the far end.
    impact_speed : float
        U_p of the runs, in σ/τ (the amplitude is given in units of it).

    Returns
    -------
    dict
        As each case of :func:`decay_far`; ``parameters`` holds ``runs`` and ``n``.
    """
    from ..analysis.attenuation import analyse
    from ..engine.runfile.reader import load_run

    paths = [str(p) for p in paths]
    grid, amplitude, arrival = _profiles(dict(runs=paths), tuple(skip))
    n = int(load_run(paths[0], streams=["packing"])["packing"].n)
    result = analyse(grid, amplitude.mean(axis=0), arrival.mean(axis=0))
    fits = {name: None if f is None else f.as_dict() for name, f in (
        ("exponential", result.exponential), ("power", result.power),
        ("shock_time", result.shock_time))}
    return dict(label=label, parameters=dict(runs=paths, n=n, impact_speed=impact_speed),
                seeds=list(range(len(paths))), n=n, model=result.regimes.model,
                crossover=result.regimes.crossover, max_overlap=None, energy_drift=None,
                grid=grid, amplitude=amplitude.mean(axis=0) / impact_speed,
                arrival=arrival.mean(axis=0), local_r=_local(grid, amplitude),
                local_beta=_local(grid, arrival, growth=True), **fits)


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


def _decay_figure(path, studies):
    from .figures import plain_log_axis, pyplot, save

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
            fit = case["power"] if name == "local_r" else case["shock_time"]
            if fit:  # the protocol's one fit over its range
                ax.hlines(fit["value"], *fit["x_range"], color="b", lw=2, alpha=0.5,
                          label=f"protocol's fit {fit['value']:.3f} ± {fit['error']:.3f}")
            exp = case["exponential"]
            if name == "local_r" and exp:  # A ∝ e^{-λn} has d ln A / d ln n = -λ n
                n = np.geomspace(*exp["x_range"], 20)
                ax.plot(n, exp["value"] * n, "g--", lw=1, label="exponential regime: λn")
            plain_log_axis(ax)
            ax.set_xlabel("n, grains travelled (window centre; windows × 2)")
            ax.set_ylabel(f"local {words}")
            ax.set_title(f"{study}: {case['label']}, N = {case['n']}, "
                         f"{len(case['seeds'])} seed(s)", fontsize=9)
        left.legend(fontsize=9)
    save(fig, path)


def main(argv=None):
    """The command line: read the studies' outputs, write tables, figures and larger.json."""
    p = argparse.ArgumentParser(prog="python -m openmm_granular.paper.larger",
                                description=__doc__.splitlines()[0])
    p.add_argument("--fig2b", type=Path, nargs="*", default=[],
                   help="fig2b.json of the 1600-layer protocol runs")
    p.add_argument("--fig2c", type=Path, nargs="*", default=[],
                   help="fig2c.json of the jammed runs (the ensemble, the long box)")
    p.add_argument("--case", nargs="+", action="append", default=[],
                   metavar=("LABEL", "RUN"),
                   help="a case from run files without a protocol summary: its label, then "
                        "one run file per seed (repeat for more cases; study 'runs')")
    p.add_argument("--sound", type=Path,
                   help="a sound-damping sweep's out folder (its index.csv): summarised as "
                        "the sound_damping protocol would, with its packaged parameters")
    p.add_argument("--out", type=Path, required=True, help="folder for tables and figures")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    record, studies = {}, {}
    for path in args.fig2b:
        studies[f"fig2b-{path.parent.name}"] = decay_far(path)
    for path in args.fig2c:
        studies[f"fig2c-{path.parent.name}"] = decay_far(path)
    if args.case:
        studies["runs"] = [decay_runs(label, runs) for label, *runs in args.case]
    if studies:
        _write_local(args.out / "local_exponents.csv", studies)
        _decay_figure(args.out / "local_exponents.png", studies)
        record["decay"] = studies
    if record:
        (args.out / "larger.json").write_text(json.dumps(plain(record), indent=1, allow_nan=False))
    if args.sound:
        from . import sound_damping
        from .registry import config_path

        rows = list(csv.DictReader(open(args.sound / "index.csv")))
        paths = [r["path"] for r in rows if r["status"] != "failed"]
        sound_damping.summarise(paths, sound_damping.load(config_path("sound_damping")),
                                args.out)
    print(f"-> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
