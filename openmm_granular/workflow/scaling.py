"""Power-law exponents of a sweep's quantities against its varied keys (``scaling.csv``).

Each seed's runs give one weighted fit of log q against log x; the exponents are then
averaged over seeds, with the package's ensemble error (the larger of the standard error
over seeds and the mean fit error over √seeds).  :func:`plot_scaling` draws each fit
beside the reference exponent of the theory.

Reduced units throughout: σ, m, K, τ; energies in K, pressures in K/σ², speeds in σ/τ.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..analysis.theory import PRESSURE_ENERGY_EXPONENT, SOUND_ENERGY_EXPONENT

__all__ = ["SCALED", "SCALING_COLUMNS", "REFERENCE_EXPONENTS", "scaling", "scalings",
           "plot_scaling"]

#: The quantities a sweep scales against each varied key in ``scaling.csv``; a fluid
#: sweep's energy key (``energy_factor``, ``impact_speed``) is replaced by the row's
#: ``injected_energy`` (E_SW, K), the abscissa of the Fig. 3b inset.
SCALED = dict(impulse=("amplitude_rate", "exponential_rate"),
              fluid=("state_pressure", "contact_pressure", "temperature", "sound_speed"))
#: The columns of a :func:`scaling` row beside the other varied keys' values.
SCALING_COLUMNS = ("x", "quantity", "exponent", "exponent_error", "seed_error", "fit_error",
                   "seeds", "per_seed")
_ENERGY_KEYS = ("energy_factor", "impact_speed")


def scaling(rows, x, quantities, *, by=()):
    """Power-law exponents q ∝ x^a over the runs of each seed, averaged over seeds.

    Each seed's runs (with the same values of the ``by`` keys) give one weighted fit
    (:func:`~openmm_granular.analysis.fits.fit_power_law` in log q against log x, weighted by the
    rows' ``q_error`` where every point has one, else unweighted); the exponents are then
    averaged over seeds.  The error quoted is, as for every ensemble fit here
    (:func:`~openmm_granular.analysis.ensemble.combined_error`), the larger of the standard error
    over seeds (the packing-to-packing scatter, which a single fit cannot see) and the
    per-seed fit error divided by √(seeds) (what the fits' own errors allow).

    Parameters
    ----------
    rows : list of dict
        Sweep rows (:func:`sweep`'s return value, or ``index.csv`` read as numbers).
    x : str
        The column scaled against (a varied key, or ``injected_energy``; > 0).
    quantities : sequence of str
        Columns to scale (> 0 where used; non-finite values are left out).
    by : sequence of str
        Other varied keys: one result per combination of their values.

    Returns
    -------
    list of dict
        Per combination of ``by`` and quantity: the ``by`` values, ``x``, ``quantity``,
        ``exponent`` (mean over seeds), ``exponent_error`` (the error quoted, above),
        ``seed_error`` (the standard error over seeds; NaN with one seed), ``fit_error``
        (the mean of the per-seed fit errors), ``seeds`` (how many had at least three
        usable runs) and ``per_seed`` ("seed:a" pairs, ``;``-separated).  A combination
        where no seed has three usable runs is left out.
    """
    from ..analysis.ensemble import combined_error, mean_and_error
    from ..analysis.fits import fit_power_law, usable_errors

    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in by), {}).setdefault(r["seed"], []).append(r)
    out = []
    for combo, seeds in groups.items():
        for q in quantities:
            fits = {}
            for seed, members in seeds.items():
                u = np.array([float(m.get(x, math.nan)) for m in members])
                v = np.array([float(m.get(q, math.nan)) for m in members])
                e = np.array([float(m.get(f"{q}_error", math.nan)) for m in members])
                ok = np.isfinite(u) & np.isfinite(v) & (u > 0) & (v > 0)
                if np.unique(u[ok]).size < 3:
                    continue
                fits[seed] = fit_power_law(u[ok], v[ok], growth=True,
                                           y_error=usable_errors(e[ok]))
            if not fits:
                continue
            mean, seed_error = mean_and_error([f.value for f in fits.values()])
            fit_error = float(np.mean([f.error for f in fits.values()]))
            error = combined_error(fit_error / math.sqrt(len(fits)), seed_error)
            numbers = (x, q, mean, error, seed_error, fit_error, len(fits),
                       ";".join(f"{s}:{f.value:.6g}" for s, f in fits.items()))
            out.append(dict(zip(by, combo), **dict(zip(SCALING_COLUMNS, numbers))))
    return out


#: Lines drawn beside the measured scalings: (x, quantity) -> (exponent, label).
REFERENCE_EXPONENTS = {
    ("injected_energy", "sound_speed"): (SOUND_ENERGY_EXPONENT, "E^{1/10} (paper)"),
    ("injected_energy", "contact_pressure"): (PRESSURE_ENERGY_EXPONENT,
                                              "E^{3/5} (E ~ P^{5/3}, scaling)"),
    ("injected_energy", "temperature"): (1.0, "E^1"),
    ("mass_disorder", "amplitude_rate"): (2.0, "ε² (collision model)"),
    ("mass_disorder", "exponential_rate"): (2.0, "ε² (collision model)"),
}


_UNITS = dict(injected_energy="K", state_pressure="K/σ²", contact_pressure="K/σ²",
              temperature="K per grain", sound_speed="σ/τ", impact_speed="σ/τ",
              amplitude_rate="1/grain", exponential_rate="1/grain")


def plot_scaling(rows, exponents, path):
    """One log-log panel per :func:`scaling` row: each seed's runs, its fit, the reference.

    Parameters
    ----------
    rows : list of dict
        The sweep rows the exponents were fitted to.
    exponents : list of dict
        :func:`scaling`'s rows.
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
    """
    from ..analysis.plotting import pyplot, save

    plt = pyplot()
    columns = min(3, len(exponents))
    lines = -(-len(exponents) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(4.6 * columns, 3.8 * lines),
                             squeeze=False)
    for ax in axes.flat[len(exponents):]:
        ax.set_visible(False)
    for ax, e in zip(axes.flat, exponents):
        at = {k: v for k, v in e.items() if k not in SCALING_COLUMNS}
        members = [r for r in rows if all(r[k] == v for k, v in at.items())]
        x, q = e["x"], e["quantity"]
        for i, seed in enumerate(dict.fromkeys(r["seed"] for r in members)):
            mine = [r for r in members if r["seed"] == seed]
            u = np.array([float(r.get(x, math.nan)) for r in mine])
            v = np.array([float(r.get(q, math.nan)) for r in mine])
            err = np.array([float(r.get(f"{q}_error", math.nan)) for r in mine])
            ax.errorbar(u, v, yerr=np.where(np.isfinite(err), err, 0), fmt="o-", ms=3,
                        lw=0.6, color=f"C{i % 10}", alpha=0.8,
                        label=f"each of {e['seeds']} seeds" if i == 0 else None)
        u = np.array([float(r.get(x, math.nan)) for r in members])
        v = np.array([float(r.get(q, math.nan)) for r in members])
        ok = np.isfinite(u) & np.isfinite(v) & (u > 0) & (v > 0)
        grid = np.geomspace(u[ok].min(), u[ok].max(), 50)
        u0, v0 = np.exp(np.mean(np.log(u[ok]))), np.exp(np.mean(np.log(v[ok])))
        ax.plot(grid, v0 * (grid / u0) ** e["exponent"], "k--", zorder=3,
                label=f"mean a = {e['exponent']:.4g} ± {e['exponent_error']:.2g}")
        if (x, q) in REFERENCE_EXPONENTS:
            a, label = REFERENCE_EXPONENTS[(x, q)]
            ax.plot(grid, v0 * (grid / u0) ** a, "r-", lw=3, alpha=0.4, zorder=1, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(plt.NullFormatter())  # minor labels collide in x
        ax.set_xlabel(f"{x} ({_UNITS.get(x, '')})".replace(" ()", ""))
        ax.set_ylabel(f"{q} ({_UNITS.get(q, '')})".replace(" ()", ""))
        where = ", ".join(f"{k} = {v}" for k, v in at.items())
        ax.set_title(f"{q} ∝ {x}^a over {e['seeds']} seeds{f' ({where})' if where else ''}",
                     fontsize=9)
        ax.legend(fontsize=9)  # three entries: the seeds, the mean fit, the reference
    save(fig, path)
    return Path(path)


def scalings(rows, vary, task):
    """:func:`scaling` against each varied key with three or more positive values."""
    keys = list(vary)
    out = []
    for key in keys:
        values = vary[key]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
                      for v in values)
        if not numeric or len(set(values)) < 3:
            continue
        x = "injected_energy" if task == "fluid" and key in _ENERGY_KEYS else key
        out += scaling(rows, x, SCALED[task], by=[k for k in keys if k != key])
    return out
