"""The 1D chain checks of the paper's appendix: a solitary wave across one mass interface.

A Nesterenko solitary wave launched in a uniform chain (masses 1) meets beads of mass A
from ``interface`` on.  The quasi-particle collision model predicts that the leading
transmitted wave carries T_E/T_0 = 4A/(1+A)² of the incident energy and the reflected one
((1-A)/(1+A))².  Measured here: T_0 and T_E as the pulse energy (kinetic + potential in a
window around the tracked leading pulse, median over the stated stretches of the path),
and the energy left behind the interface at the end of the run (the reflected wave, plus
the small trailing train of the initial impulse, which the uniform case A = 1 measures).

The disordered-chain part of the appendix check (rate vs ε) is not in this script yet.

Output: a table on stdout, ``<out>/chain_1d.json`` (``chain_1d-quick.json``) with every
number, and ``<out>/chain_1d_interface.png``.  Reduced units throughout: σ, m, K, τ.

Usage::

    python protocols/chain_1d.py [--quick] [--config FILE] [--out runs/chain_1d]
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

import openmm_granular as g
from openmm_granular.fronts import track_pulse
from openmm_granular.theory import reflected_energy, transmitted_energy

HERE = Path(__file__).resolve().parent

#: Keys of the [interface] table and their types.
KEYS = dict(ratios=list, beads=int, interface=int, impact_speed=float, duration=float,
            interval=int, incident=list, transmitted=list, window=float, platform=str)


def load_parameters(path, *, quick=False):
    """The ``[interface]`` table, updated by ``[quick]``, checked key by key."""
    with open(path, "rb") as f:
        config = tomllib.load(f)
    p = dict(config.get("interface", {}))
    if quick:
        p.update(config.get("quick", {}))
    for key, value in p.items():
        if key not in KEYS:
            raise ValueError(f"{path}: unknown key {key!r} in [interface]; known: {sorted(KEYS)}")
        if KEYS[key] is float and isinstance(value, int):
            p[key] = value = float(value)
        if not isinstance(value, KEYS[key]):
            raise ValueError(f"{path}: key {key!r} must be {KEYS[key].__name__}, got {value!r}")
    missing = set(KEYS) - set(p)
    if missing:
        raise ValueError(f"{path}: missing keys {sorted(missing)} in [interface]")
    return p


def interface_run(ratio, p):
    """Energies of the incident, transmitted and left-behind waves for one ratio A."""
    base = g.chain(p["beads"], room=(1.0, 20.0))
    masses = np.ones(p["beads"])
    masses[p["interface"]:] = ratio
    packing = base.with_masses(masses)
    run = g.run_impulse(packing, p["impact_speed"], duration=p["duration"],
                        interval=p["interval"], platform=p["platform"])
    b = run.streams["bins"]
    x = run.bins.centers
    track = track_pulse(x, b["time"], b["vx"], kinetic=b["kinetic_bin"],
                        potential=b["potential_bin"], window=p["window"])
    travelled = track.position - packing.positions[0, 0]

    def median_energy(stretch):
        inside = (travelled > stretch[0]) & (travelled < stretch[1])
        if not inside.any():
            raise RuntimeError(f"the pulse never crossed {stretch} grains; run longer")
        return float(np.nanmedian(track.energy[inside]))

    t0 = median_energy(p["incident"])
    te = median_energy(p["transmitted"])
    energy = b["kinetic_bin"][-1] + b["potential_bin"][-1]
    behind = float(energy[x < packing.positions[p["interface"], 0] - 0.5].sum())
    return dict(ratio=ratio, incident=t0, transmitted=te / t0, behind=behind / t0,
                model_transmitted=float(transmitted_energy(ratio)),
                model_reflected=float(reflected_energy(ratio)),
                max_overlap=run.max_overlap, energy_drift=run.energy_drift)


def plot(rows, path):
    """Transmitted and left-behind energy against A, with the model curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = np.array([r["ratio"] for r in rows])
    grid = np.linspace(min(a.min(), 0.75), max(a.max(), 1.3), 200)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(5, 6), sharex=True)
    top.plot(grid, transmitted_energy(grid), "k-", label="model 4A/(1+A)²")
    top.plot(a, [r["transmitted"] for r in rows], "ro", label="measured: leading pulse")
    top.set_ylabel("T_E / T_0")
    top.legend()
    bottom.plot(grid, reflected_energy(grid), "k-", label="model ((1−A)/(1+A))²")
    bottom.plot(a, [r["behind"] for r in rows], "bs", label="measured: left behind")
    bottom.set_xlabel("mass ratio A = m₂/m₁")
    bottom.set_ylabel("energy / T_0")
    bottom.legend()
    fig.suptitle("Solitary wave across one mass interface (1D Hertz chain)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    """Run the interface check; print the table, write the JSON and the figure."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="two ratios (~10 s)")
    parser.add_argument("--config", type=Path, default=HERE / "chain_1d.toml")
    parser.add_argument("--out", type=Path, default=Path("runs/chain_1d"))
    args = parser.parse_args(argv)
    p = load_parameters(args.config, quick=args.quick)
    rows = [interface_run(a, p) for a in p["ratios"]]
    print(f"{'A':>6} {'T_E/T_0':>9} {'model':>9} {'rel.diff':>9} {'behind/T_0':>11} "
          f"{'model refl.':>11} {'max δ/σ':>8}")
    for r in rows:
        print(f"{r['ratio']:>6.3f} {r['transmitted']:>9.5f} {r['model_transmitted']:>9.5f} "
              f"{r['transmitted'] / r['model_transmitted'] - 1:>+9.2%} {r['behind']:>11.5f} "
              f"{r['model_reflected']:>11.5f} {r['max_overlap']:>8.4f}")
    args.out.mkdir(parents=True, exist_ok=True)
    name = "chain_1d-quick" if args.quick else "chain_1d"
    plot(rows, args.out / f"{name}_interface.png")
    (args.out / f"{name}.json").write_text(json.dumps(dict(
        protocol="chain_1d", quick=args.quick, parameters=p, version=g.__version__,
        units=dict(incident="K", impact_speed="sigma/tau", duration="tau"),
        interface=rows), indent=2) + "\n")
    print(f"-> {args.out / name}.json, {args.out / name}_interface.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
