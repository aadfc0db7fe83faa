"""Fig. 3a: the longitudinal current spectrum P_l(k, ω) of the fluctuating state, as a map.

The four Fig. 3 protocols (fig3a, fig3b, fig3c, fluid_state) share one study, its
parameter file ``fig3.toml`` and its run files (``<out>/runs``, reused when complete):
jammed packings at P ≈ 1e-6 and 1e-1, an impulse that injects E_SW = f E_PC into the
fragile one (f = 1: the paper's choice, E_PC the compressed packing's potential energy),
the fluctuating state after the wave has disintegrated, its spectra, pressure and shear
modulus (:mod:`openmm_granular.figure3`).  Each protocol draws its own panel and writes
the study's JSON summary with every claim, number, error and verdict.

``--quick`` applies the ``[quick]`` table (a few minutes on 2 cores, the same code path).
Reduced units: σ, m, K, τ.

Usage::

    python protocols/fig3a.py [--quick] [--config FILE] [--out runs/fig3]
"""

import sys
from pathlib import Path

from openmm_granular import figure3

HERE = Path(__file__).resolve().parent


def main(argv=None):
    """Run the protocol (see the module docstring)."""
    return figure3.main("fig3a", __doc__, HERE / "fig3.toml", argv)


if __name__ == "__main__":
    sys.exit(main())
