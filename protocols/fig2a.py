"""Fig. 2a: a solitary wave in hexagonal lattices with weak mass disorder, both orientations.

The paper: the impulse forms a Nesterenko-like solitary wave that decays exponentially at
early times (energy rate ≈ ε²/4 per grain in its convention; the quasi-particle collision
model gives ε_A²/4 with ε_A² ≈ 2ε² the variance of neighbouring mass ratios), and later
as a triangular shock whose leading edge decays as x^{-1/2}.  This protocol measures both
regimes for a few ε and both lattice orientations, and reports what it finds, agreeing or
not (see :mod:`openmm_granular.figure2` for the outputs).

Parameters come from ``fig2a.toml`` (beside this script); ``--quick`` applies its
``[quick]`` table (about a minute on 2 cores, the same code path).  Reduced units: σ, m,
K, τ.

Usage::

    python protocols/fig2a.py [--quick] [--config FILE] [--out runs/fig2a]
"""

import sys
from pathlib import Path

from openmm_granular import figure2

HERE = Path(__file__).resolve().parent


def main(argv=None):
    """Run the protocol (see the module docstring)."""
    return figure2.main("fig2a", __doc__, HERE / "fig2a.toml", argv)


if __name__ == "__main__":
    sys.exit(main())
