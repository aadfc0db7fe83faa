"""The walk of ``run_impulse``'s packing through the engine's modules (an architecture count).

Not a speed benchmark: it follows one object through the calls and counts how often the
reader of the code must change module to follow it.  Every call into a function of
``openmm_granular`` that receives the packing (as an argument, or as ``self``'s attribute
``packing``) is recorded with its module; consecutive calls in one module are one visit.
Printed: the modules entered, the moves between modules, and the moves back to a module
already left (a climb back up the data flow), then the sequence itself.

Run it from a checkout or an install::

    python benchmarks/walk_run_impulse.py
"""

import sys

import openmm_granular as g


def walk(packing, **kwargs):
    """The modules (in call order, consecutive repeats merged) that handle ``packing``."""
    visits = []

    def profile(frame, event, arg):
        if event != "call":
            return
        module = frame.f_globals.get("__name__", "")
        if not module.startswith("openmm_granular."):
            return
        local = frame.f_locals
        holds = any(value is packing for value in local.values())
        if not holds and "self" in local:
            holds = getattr(local["self"], "packing", None) is packing
        if holds and (not visits or visits[-1] != module):
            visits.append(module)

    sys.setprofile(profile)
    try:
        g.run_impulse(packing, 0.01, **kwargs)
    finally:
        sys.setprofile(None)
    return visits


def main():
    packing = g.hexagonal(20, 4, seed=1)
    visits = walk(packing, duration=2.0, platform="Reference")
    moves = len(visits) - 1
    back = sum(1 for i, module in enumerate(visits) if module in visits[:i])
    short = [m.removeprefix("openmm_granular.") for m in visits]
    print(f"modules entered: {len(set(visits))}; moves: {moves}; back to a module left: {back}")
    print(" -> ".join(short))


if __name__ == "__main__":
    main()
