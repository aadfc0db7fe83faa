"""Fig. 2a inset: solitary-wave energy rate against ε² (protocol ``fig2a_inset``).

A thin entry point: the protocol lives in the package (:mod:`openmm_granular.paper`, see
its registry) with its parameter file, so an installed package runs it the same way::

    openmm-granular run fig2a_inset [--quick] [--config FILE] [--out DIR]
    python protocols/fig2a_inset.py [--quick] [--config FILE] [--out DIR]

Reduced units throughout: σ, m, K, τ.
"""

import sys

from openmm_granular.paper import registry

if __name__ == "__main__":
    sys.exit(registry.run("fig2a_inset"))
