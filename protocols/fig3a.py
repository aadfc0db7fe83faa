"""Fig. 3: the longitudinal current spectrum P_l(k, ω) (protocol ``fig3a``).

A thin entry point: the protocol lives in the package (:mod:`openmm_granular.paper`, see
its registry) with its parameter file, so an installed package runs it the same way::

    openmm-granular run fig3a [--quick] [--config FILE] [--out DIR]
    python protocols/fig3a.py [--quick] [--config FILE] [--out DIR]

Reduced units throughout: σ, m, K, τ.
"""

import sys

from openmm_granular.paper import registry

if __name__ == "__main__":
    sys.exit(registry.run("fig3a"))
