"""Fig. 2b: a solitary wave in hexagonal lattices with strong mass disorder, both orientations.

The paper: with strong disorder the exponential regime is "barely identifiable"; a
triangular shock soon forms and its leading edge decays as x^{-1/2}, with the same
exponent as at weak disorder.  Masses are drawn from the normal law truncated to
[0.1, 1.9] m (a plain normal law with ε ≳ 0.25 draws negative masses), so the realised
standard deviation is below the nominal ε and is what the packing records.  This
protocol measures the regimes the data select for a few ε and both orientations, and
reports what it finds (see :mod:`openmm_granular.figure2` for the outputs).

Parameters come from ``fig2b.toml`` (beside this script); ``--quick`` applies its
``[quick]`` table (a few minutes on 2 cores, the same code path).  Reduced units: σ, m,
K, τ.

Usage::

    python protocols/fig2b.py [--quick] [--config FILE] [--out runs/fig2b]
"""

import sys
from pathlib import Path

from openmm_granular import figure2

HERE = Path(__file__).resolve().parent


def main(argv=None):
    """Run the protocol (see the module docstring)."""
    return figure2.main("fig2b", __doc__, HERE / "fig2b.toml", argv)


if __name__ == "__main__":
    sys.exit(main())
