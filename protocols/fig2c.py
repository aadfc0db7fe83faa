"""Fig. 2c: a jammed packing at P ≈ 1e-6: a power law from the start (protocol ``fig2c``).

A thin entry point: the protocol lives in the package (:mod:`openmm_granular.paper`, see
its registry) with its parameter file, so an installed package runs it the same way::

    openmm-granular run fig2c [--quick] [--config FILE] [--out DIR]
    python protocols/fig2c.py [--quick] [--config FILE] [--out DIR]

Reduced units throughout: σ, m, K, τ.
"""

import sys

from openmm_granular.paper import registry

if __name__ == "__main__":
    sys.exit(registry.run("fig2c"))
