"""Step strain through the periodic box: a solid keeps a shear modulus, a gas does not."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.jamming import jammed
from openmm_granular.shear import sheared_contacts, step_strain
from openmm_granular.theory import lattice_frequencies


@pytest.mark.parametrize("orientation", ["layers", "rows"])
def test_compressed_lattice_at_rest_has_the_modulus_of_its_transverse_sound(orientation):
    """T = 0, affine shear of a Bravais lattice: G = ρ c_T² (measured: equal to 1e-4)."""
    p = g.hexagonal(20 if orientation == "layers" else 12, 12, orientation=orientation,
                    periodic_x=True, compression=0.01)
    simulation = g.make_simulation(p, dt=0.05, platform="Reference")
    result = step_strain(simulation, p, 1e-3, before=20, after=20, interval=10, blocks=2)
    k = np.array([1e-3])
    c_t = lattice_frequencies(k, compression=0.01, orientation=orientation)[1][0] / k[0]
    density = p.n / (p.box[0] * p.box[1])
    assert result.modulus == pytest.approx(density * c_t**2, rel=1e-3)


def test_sheared_contacts_are_the_contacts_of_the_sheared_lattice():
    p = g.hexagonal(10, 6, periodic_x=True, compression=0.01)
    gamma = 0.005  # stretches the ±30° bonds by ~γ/4 < δ_0: every contact stays closed
    x = p.positions.copy()
    x[:, 0] += gamma * x[:, 1]
    contacts = sheared_contacts(x, p.radii, p.box, gamma)
    assert len(contacts.i) == 3 * p.n  # an affine shear keeps every contact
    sheared = np.array([[1.0, gamma], [0.0, 1.0]])
    unsheared = sheared_contacts(p.positions, p.radii, p.box, 0.0)
    np.testing.assert_allclose(np.sort(contacts.distance),
                               np.sort(np.linalg.norm(unsheared.separation @ sheared.T, axis=1)))


def test_jammed_solid_keeps_a_shear_modulus_and_a_gas_does_not():
    rng = np.random.default_rng(0)
    solid = jammed(256, 0.1, seed=2)  # φ ≈ 1.05, compressed
    simulation = g.make_simulation(solid, dt=0.01, platform="CPU", max_overlap=0.2)
    v = 1e-3 * rng.standard_normal((solid.n, 2))
    g.set_velocities(simulation, v - v.mean(axis=0))
    simulation.step(2000)
    G = step_strain(simulation, solid, 0.005, before=5000, after=5000, interval=100,
                    settle=1000)
    assert G.modulus > 5 * G.error > 0  # measured 0.173 ± 0.003 K/σ²

    # a dilute gas (φ ≈ 0.4): a lattice spread to 1.5 σ spacing, then stirred
    lattice = g.hexagonal(16, 12, periodic_x=True)
    gas = g.Packing(1.5 * lattice.positions, lattice.radii, lattice.masses,
                    1.5 * lattice.box, (True, True), "gas")
    simulation = g.make_simulation(gas, dt=0.01, platform="CPU")
    v = 0.01 * rng.standard_normal((gas.n, 2))
    g.set_velocities(simulation, v - v.mean(axis=0))
    simulation.step(20000)
    G = step_strain(simulation, gas, 0.01, before=20000, after=20000, interval=100,
                    settle=2000)
    assert G.error > 0 and abs(G.modulus) < 3 * G.error


def test_step_strain_errors():
    p = g.hexagonal(10, 6, periodic_x=True, compression=0.01)
    simulation = g.make_simulation(p, dt=0.05, platform="Reference")
    with pytest.raises(ValueError, match="reduced form"):
        step_strain(simulation, p, 1.0, before=10, after=10, interval=5)
    open_packing = g.hexagonal(10, 6)
    with pytest.raises(ValueError, match="periodic in x and y"):
        step_strain(g.make_simulation(open_packing, dt=0.01), open_packing, 0.01, before=10,
                    after=10, interval=5)
