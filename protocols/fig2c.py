"""Fig. 2c: a solitary wave in a jammed amorphous packing at P ≈ 1e-6.

The paper: in a jammed bidisperse packing at vanishing pressure (mean overlap δ_0 ~ 1e-4)
the impulse still forms a solitary wave, but like strong mass disorder a triangular shock
soon forms and its leading edge decays as x^{-1/2}.  Here the packings come from
:func:`openmm_granular.jamming.jammed` (50:50 mixture, diameter ratio 1.4, unit masses,
FIRE to a force balance of 1e-4 P σ, cached in ``<out>/<cache>``), cut open in x for the
impact; the protocol measures the regimes the data select and reports what it finds (see
:mod:`openmm_granular.figure2` for the outputs).

Parameters come from ``fig2c.toml`` (beside this script); ``--quick`` applies its
``[quick]`` table (a few minutes on 2 cores, most of it jamming; the same code path).
Reduced units: σ (mean diameter), m, K, τ; pressure in K/σ².

Usage::

    python protocols/fig2c.py [--quick] [--config FILE] [--out runs/fig2c]
"""

import sys
from pathlib import Path

from openmm_granular import figure2

HERE = Path(__file__).resolve().parent


def main(argv=None):
    """Run the protocol (see the module docstring)."""
    return figure2.main("fig2c", __doc__, HERE / "fig2c.toml", argv, jammed_packing=True)


if __name__ == "__main__":
    sys.exit(main())
