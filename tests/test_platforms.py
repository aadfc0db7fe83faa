"""Reference, CPU and OpenCL integrate the same trajectory."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.reports.state import read_state

U_P = 0.01


def _cases():
    rng = np.random.default_rng(3)
    layers = g.hexagonal(30, 4)
    # a mass-disordered periodic packing with random velocities: collisions everywhere, 2D
    disordered = g.hexagonal(16, 6, mass_disorder=0.3, seed=2, periodic_x=True)
    return {
        "layers": (layers, g.impulse_velocities(layers, U_P)),
        "disordered": (disordered, U_P * rng.standard_normal((disordered.n, 2))),
    }


CASES = _cases()


def _run(name, platform, precision=None, steps=1000):
    packing, v = CASES[name]
    sim = g.make_simulation(packing, dt=g.default_timestep(3 * U_P, packing.masses),
                            platform=platform, precision=precision)
    g.set_velocities(sim, v)
    sim.step(steps)
    return read_state(sim)


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("platform, precision, v_tol", [
    ("CPU", None, 1e-4),
    ("OpenCL", "double", 1e-6),
    ("OpenCL", "mixed", 1e-4),
])
def test_platforms_agree_over_1000_steps(name, platform, precision, v_tol, request):
    if platform == "OpenCL":
        request.getfixturevalue("require_opencl")
    reference = _run(name, "Reference")
    other = _run(name, platform, precision)
    assert reference.potential_energy > 0
    # positions agree to 1e-6 σ on every platform; velocities to 1e-6 U_p in double and
    # 1e-4 U_p in mixed precision (float32 forces at overlaps ~1e-2)
    np.testing.assert_allclose(other.positions, reference.positions, rtol=0, atol=1e-6)
    np.testing.assert_allclose(other.velocities, reference.velocities, rtol=0, atol=v_tol * U_P)
    assert other.max_abs_z == 0.0
