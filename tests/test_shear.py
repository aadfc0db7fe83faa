"""Step strain through the periodic box: a solid keeps a shear modulus, a gas does not."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.model.jamming import jammed
from openmm_granular.analysis.shear import square_modulus, step_modulus
from openmm_granular.engine.run.sheared import sheared_contacts
from openmm_granular.engine.run.strain import load_strain, save_strain, square_strain, step_strain
from openmm_granular.analysis.theory import lattice_frequencies


@pytest.mark.parametrize("orientation", ["layers", "rows"])
def test_compressed_lattice_at_rest_has_the_modulus_of_its_transverse_sound(orientation):
    """T = 0, affine shear of a Bravais lattice: G = ρ c_T² (measured: equal to 1e-4)."""
    p = g.hexagonal(20 if orientation == "layers" else 12, 12, orientation=orientation,
                    periodic_x=True, compression=0.01)
    simulation = g.make_simulation(p, dt=0.05, platform="Reference")
    result = step_modulus(step_strain(simulation, p, 1e-3, before=20, after=20, interval=10),
                          blocks=2)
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
    G = step_modulus(step_strain(simulation, solid, 0.005, before=5000, after=5000,
                                 interval=100, settle=1000))
    assert G.modulus > 5 * G.error > 0  # measured 0.173 ± 0.003 K/σ²

    _assert_gas_has_no_modulus(rng, lambda simulation, gas: step_modulus(step_strain(
        simulation, gas, 0.01, before=20000, after=20000, interval=100, settle=2000)))


def test_step_strain_errors():
    p = g.hexagonal(10, 6, periodic_x=True, compression=0.01)
    simulation = g.make_simulation(p, dt=0.05, platform="Reference")
    with pytest.raises(ValueError, match="reduced form"):
        step_strain(simulation, p, 1.0, before=10, after=10, interval=5)
    open_packing = g.hexagonal(10, 6)
    with pytest.raises(ValueError, match="periodic in x and y"):
        step_strain(g.make_simulation(open_packing, dt=0.01), open_packing, 0.01, before=10,
                    after=10, interval=5)


def _stirred_gas(rng, temperature_speed=0.01):
    """A dilute gas (φ ≈ 0.4): a lattice spread to 1.5 σ spacing, then stirred."""
    lattice = g.hexagonal(16, 12, periodic_x=True)
    gas = g.Packing(1.5 * lattice.positions, lattice.radii, lattice.masses,
                    1.5 * lattice.box, (True, True), "gas")
    simulation = g.make_simulation(gas, dt=0.01, platform="CPU")
    v = temperature_speed * rng.standard_normal((gas.n, 2))
    g.set_velocities(simulation, v - v.mean(axis=0))
    simulation.step(5000)
    return gas, simulation


def _assert_gas_has_no_modulus(rng, measure):
    gas, simulation = _stirred_gas(rng)
    G = measure(simulation, gas)
    assert G.error > 0 and abs(G.modulus) < 3 * G.error


def test_square_wave_strain_tells_a_solid_from_a_gas():
    """The lock-in strain: G > 0 for the jammed solid, 0 for the gas, G(t) reported."""
    rng = np.random.default_rng(1)
    solid = jammed(256, 0.1, seed=2)
    simulation = g.make_simulation(solid, dt=0.01, platform="CPU", max_overlap=0.2)
    v = 1e-3 * rng.standard_normal((solid.n, 2))
    g.set_velocities(simulation, v - v.mean(axis=0))
    G = square_modulus(square_strain(simulation, solid, 1e-3, half_period=1000, cycles=3,
                                     interval=50, settle=200))
    assert G.switches == 6 and G.relaxation.shape == G.relaxation_time.shape == (20,)
    assert G.time.shape == G.stress.shape == G.strain.shape == (7 * 20,)
    np.testing.assert_allclose(np.unique(G.strain), [0.0, 1e-3])
    assert G.modulus > 5 * G.error > 0
    assert G.affine > 0  # the instantaneous response of a solid resists the shear

    _assert_gas_has_no_modulus(rng, lambda simulation, gas: square_modulus(square_strain(
        simulation, gas, 0.01, half_period=1000, cycles=6, interval=50, settle=200)))


def test_square_wave_strain_errors():
    p = g.hexagonal(10, 6, periodic_x=True, compression=0.01)
    simulation = g.make_simulation(p, dt=0.05, platform="Reference")
    with pytest.raises(ValueError, match="reduced form"):
        square_strain(simulation, p, 1.0, half_period=10, cycles=2, interval=5)
    with pytest.raises(ValueError, match="cycles"):
        square_strain(simulation, p, 1e-3, half_period=10, cycles=1, interval=5)
    with pytest.raises(ValueError, match="multiple of interval"):
        square_strain(simulation, p, 1e-3, half_period=12, cycles=2, interval=5)
    with pytest.raises(ValueError, match="settle"):
        square_strain(simulation, p, 1e-3, half_period=10, cycles=2, interval=5, settle=8)


def test_square_wave_strain_file_round_trip(tmp_path):
    p = g.hexagonal(10, 6, periodic_x=True, compression=0.01)
    simulation = g.make_simulation(p, dt=0.05, platform="Reference")
    record = square_strain(simulation, p, 1e-3, half_period=10, cycles=2, interval=5)
    path = save_strain(record, tmp_path / "s.h5", state="abc", gamma=1e-3)
    again = load_strain(path, state="abc", gamma=1e-3)
    result, other = square_modulus(record), square_modulus(again)
    assert other.modulus == result.modulus and other.switches == result.switches == 4
    np.testing.assert_array_equal(other.relaxation, result.relaxation)
    assert load_strain(path, state="abd", gamma=1e-3) is None
    assert load_strain(tmp_path / "absent.h5", state="abc") is None
    with pytest.raises(ValueError, match="step_modulus needs a step strain"):
        step_modulus(record)


def test_the_stress_meter_equals_a_fresh_sheared_search_as_grains_move_and_the_strain_switches():
    from openmm_granular.engine.run.sheared import shear_stress, stress_meter

    p = jammed(128, 1e-2, seed=3)
    law = g.ContactLaw(p.radii, 1.0, 2.5, True)
    rng = np.random.default_rng(0)
    measure = stress_meter(p, law, 0.05)
    x = p.positions.copy()
    v = rng.normal(scale=0.01, size=(p.n, 2))
    old = 0.0
    for gamma in (0.0, 0.05, 0.05, -0.05, 0.0, 0.05):
        x[:, 0] += (gamma - old) * x[:, 1]       # the affine map of a switch
        x += rng.uniform(-0.04, 0.04, x.shape)   # and some motion, within the skin or not
        old = gamma
        fresh = shear_stress(x, v, p.masses, p.radii, p.box, gamma, law)
        assert measure(x, v, gamma) == pytest.approx(fresh, rel=1e-11, abs=1e-14)
    with pytest.raises(ValueError, match="gamma_max"):
        measure(x, v, 0.1)


def test_a_neighbour_list_keeps_its_pairs_when_folded_grains_cross_the_box_edge():
    """Positions folded into a periodic box (the stress meter's sheared coordinates) jump by
    L where a grain crosses an edge: not a move.  Counted as one, a fluid's σ_xy report
    searched its pairs afresh at nearly every report (574 of 750 at N = 4000)."""
    from openmm_granular.engine.model.contacts import NeighborList

    p = jammed(128, 1e-2, seed=3)
    nl = NeighborList(p.radii, (True, True))
    folded = np.mod(p.positions, p.box)
    nl.contacts(folded, p.box)
    moved = np.mod(folded + [0.1, -0.05], p.box)  # within skin/2; some grains cross edges
    assert np.abs(moved - folded).max() > p.box.min() / 2  # folded back: they jumped by L
    got = nl.contacts(moved, p.box)
    want = g.find_contacts(moved, p.radii, p.box, p.periodic)
    assert nl.searches == 1
    np.testing.assert_array_equal(np.sort(got.distance), np.sort(want.distance))
