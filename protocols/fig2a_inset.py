"""Fig. 2a inset: the solitary-wave energy against grains travelled, and its rate against ε².

The paper: ⟨T_n⟩/T_0 ~ exp(-n ε²/4) (ε "the variance" of the masses), in very good
agreement with its hexagonal packings.  Measured here for several weak ε, many seeds and
both orientations: the ensemble-mean pulse energy (kinetic + potential within 3 σ of the
tracked leading pulse), its exponential rate, the collision model evaluated on the same
realised masses along the lattice lanes, its small-disorder rate ε_A²/4 (ε_A² ≈ 2ε² the
variance of neighbouring mass ratios for our ε = standard deviation) and the paper's
ε²/4 read literally; and the fitted exponent of rate ∝ ε^γ (model: 2).  Whatever the
ratio of measured to modelled rates, it is reported (:func:`openmm_granular.figure2.run_inset`).

Parameters come from ``fig2a_inset.toml`` (beside this script); ``--quick`` applies its
``[quick]`` table (a minute or two on 2 cores, the same code path).  Reduced units: σ, m,
K, τ.

Usage::

    python protocols/fig2a_inset.py [--quick] [--config FILE] [--out runs/fig2a_inset]
"""

import sys
from pathlib import Path

from openmm_granular import figure2

HERE = Path(__file__).resolve().parent


def main(argv=None):
    """Run the protocol (see the module docstring)."""
    return figure2.main("fig2a_inset", __doc__, HERE / "fig2a_inset.toml", argv, inset=True)


if __name__ == "__main__":
    sys.exit(main())
