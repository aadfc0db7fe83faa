"""Fig. 3: the fluctuating state: pressure, sound, G (protocol ``fluid_state``).

A thin entry point: the protocol lives in the package (:mod:`openmm_granular.paper`, see
its registry) with its parameter file, so an installed package runs it the same way::

    openmm-granular run fluid_state [--quick] [--config FILE] [--out DIR]
    python protocols/fluid_state.py [--quick] [--config FILE] [--out DIR]

Reduced units throughout: σ, m, K, τ.
"""

import sys

from openmm_granular.paper import registry

if __name__ == "__main__":
    sys.exit(registry.run("fluid_state"))
