"""Fig. 1: grains coloured by speed as the wave crosses (protocol ``snapshots``).

A thin entry point: the protocol lives in the package (:mod:`openmm_granular.paper`, see
its registry) with its parameter file, so an installed package runs it the same way::

    openmm-granular run snapshots [--quick] [--config FILE] [--out DIR]
    python protocols/snapshots.py [--quick] [--config FILE] [--out DIR]

Reduced units throughout: σ, m, K, τ.
"""

import sys

from openmm_granular.paper import registry

if __name__ == "__main__":
    sys.exit(registry.run("snapshots"))
