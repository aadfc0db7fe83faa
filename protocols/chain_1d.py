"""Appendix (1D): a solitary wave across one mass interface,  (protocol ``chain_1d``).

A thin entry point: the protocol lives in the package (:mod:`openmm_granular.paper`, see
its registry) with its parameter file, so an installed package runs it the same way::

    openmm-granular run chain_1d [--quick] [--config FILE] [--out DIR]
    python protocols/chain_1d.py [--quick] [--config FILE] [--out DIR]

Reduced units throughout: σ, m, K, τ.
"""

import sys

from openmm_granular.paper import registry

if __name__ == "__main__":
    sys.exit(registry.run("chain_1d"))
