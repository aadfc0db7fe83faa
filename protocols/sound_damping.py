"""Sound damping Γ_L(k) down to k ≈ 0.05/σ over packings (protocol ``sound_damping``).

A larger-size study (issue 21: hours on 2 cores at its default size; not run by
``reproduce`` unless asked with ``--only sound_damping``).  A thin entry point: the
protocol lives in the package (:mod:`openmm_granular.paper.sound_damping`) with its
parameter file::

    openmm-granular run sound_damping [--quick] [--config FILE] [--out DIR]
    python protocols/sound_damping.py [--quick] [--config FILE] [--out DIR]

Reduced units throughout: σ, m, K, τ.
"""

import sys

from openmm_granular.paper import registry

if __name__ == "__main__":
    sys.exit(registry.run("sound_damping"))
