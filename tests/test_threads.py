"""The plugin's pair loop in its two forms (SIMD lanes, one pair at a time) and the whole
step on threads: the forces against the numpy Hertz law on jammed, random and lattice
packings and at exactly the contact distance; the trajectories of 1, 2 and 3 threads equal
to the bit; the energy conserved.  The forms and threads are forced through the plugin's
tuning knobs (``GRANULAR_PAIR_LOOP``, ``GRANULAR_THREAD_GRAINS``, read when a context is
made).  Reduced units (σ = m = K = 1)."""


import numpy as np
import openmm
import pytest

import openmm_granular as g
from openmm_granular.engine.law import plugin
from openmm_granular.engine.law.system import build_system
from openmm_granular.engine.law.forces import hertz_energy, hertz_force_magnitude


#: every test here needs the plugin (conftest.native_plugin: skipped, or failed under
#: GRANULAR_REQUIRE_PLUGIN=1, where it cannot be had)
pytestmark = pytest.mark.usefixtures("native_plugin")


@pytest.fixture
def knobs(monkeypatch):
    def set_knobs(loop=None, grains=None):
        for name, value in (("GRANULAR_PAIR_LOOP", loop), ("GRANULAR_THREAD_GRAINS", grains)):
            if value is None:
                monkeypatch.delenv(name, raising=False)
            else:
                monkeypatch.setenv(name, str(value))
    return set_knobs


def _all_pairs(packing):
    """The numpy Hertz law over every pair (minimum image where periodic)."""
    x, radii = packing.positions, packing.radii
    d = x[None, :, :] - x[:, None, :]  # d[i, j] = x_j - x_i
    for axis in range(2):
        if packing.periodic[axis]:
            d[..., axis] -= packing.box[axis] * np.round(d[..., axis] / packing.box[axis])
    r = np.sqrt((d ** 2).sum(-1))
    sigma = radii[:, None] + radii[None, :]
    upper = np.triu(np.ones_like(r, dtype=bool), 1) & (r < sigma) & (r > 0)
    i, j = np.nonzero(upper)
    energy = hertz_energy(r[i, j], sigma[i, j]).sum()
    pair = d[i, j] * (hertz_force_magnitude(r[i, j], sigma[i, j]) / r[i, j])[:, None]  # on j
    forces = np.zeros_like(x)
    np.add.at(forces, j, pair)
    np.subtract.at(forces, i, pair)
    return energy, forces, np.abs(pair).max(initial=0.0)


def _plugin(packing, threads=1):
    system, _ = build_system(packing, contact_force="plugin", threads=threads, max_overlap=1.0)
    context = openmm.Context(system, openmm.VerletIntegrator(0.001),
                             openmm.Platform.getPlatformByName("Reference"))
    xyz = np.zeros((packing.n, 3))
    xyz[:, :2] = packing.positions
    context.setPositions(xyz)
    state = context.getState(getForces=True, getEnergy=True)
    return state.getPotentialEnergy()._value, state.getForces(asNumpy=True)._value[:, :2]


def _packings():
    jammed = g.jammed(300, 1e-2, seed=4)
    squeezed = g.Packing(jammed.positions * 0.97, jammed.radii, jammed.masses, jammed.box * 0.97,
                         jammed.periodic)
    rng = np.random.default_rng(3)
    n = 400
    side = np.sqrt(n * np.pi * 0.25 / 0.95)
    random = g.Packing(rng.uniform(0, side, (n, 2)), rng.uniform(0.4, 0.6, n), np.ones(n),
                       np.array([side, side]), (True, True))
    lattice = g.hexagonal(30, 10, orientation="layers", mass_disorder=0.1, seed=1)
    pushed = lattice.positions.copy()
    pushed[::17, 0] += 0.01  # a few into their neighbours, the rest within round-off
    lattice = g.Packing(pushed, lattice.radii, lattice.masses, lattice.box, lattice.periodic)
    # exactly at the contact distance (exact in binary), and a pair just inside it
    exact = g.Packing(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 5.0], [0.75, 5.0], [10.0, 0.0],
                                [10.999999, 0.0]]),
                      np.array([0.5, 0.5, 0.25, 0.5, 0.5, 0.5]), np.ones(6),
                      np.array([20.0, 20.0]), (False, False))
    # periodic boxes of 2, 3 and 5 cells a side (the list's rows of one cell each, the same
    # row above and below; and rows that wrap), squeezed so that most listed pairs touch
    small = {}
    for name, n in (("two cells", 16), ("three cells", 36), ("five cells", 64)):
        p = g.jammed(n, 1e-2, seed=5)
        small[name] = g.Packing(p.positions * 0.97, p.radii, p.masses, p.box * 0.97, p.periodic)
    return {"jammed": jammed, "squeezed": squeezed, "random": random, "lattice": lattice,
            "exact": exact, **small}


PACKINGS = _packings()


@pytest.mark.parametrize("name", list(PACKINGS))
def test_both_forms_give_the_numpy_law(name, knobs):
    packing = PACKINGS[name]
    energy, forces, largest = _all_pairs(packing)
    results = {}
    for loop in ("lanes", "scalar"):
        knobs(loop=loop)
        results[loop] = _plugin(packing)
    (e_lanes, f_lanes), (e_scalar, f_scalar) = results["lanes"], results["scalar"]
    assert np.array_equal(f_lanes, f_scalar), "the lanes give the scalar loop's forces to the bit"
    assert np.all(np.isfinite(f_lanes))
    # to round-off of the pair forces (a jammed packing's net forces nearly cancel)
    np.testing.assert_allclose(f_lanes, forces, rtol=0, atol=1e-14 * largest)
    np.testing.assert_allclose([e_lanes, e_scalar], energy, rtol=1e-13, atol=1e-300)
    if name == "exact":
        assert np.all(f_lanes[:4] == 0), "no force at exactly R_i + R_j"
        assert f_lanes[5, 0] > 0 and f_lanes[4, 0] == -f_lanes[5, 0]


def _run(packing, threads, speed, steps=300):
    simulation = g.make_simulation(packing, dt=0.005, platform="Reference", threads=threads,
                                   integrator="velocity-verlet", contact_force="plugin")
    g.set_velocities(simulation, g.impulse_velocities(packing, speed))
    simulation.step(steps)
    state = simulation.context.getState(getPositions=True, getVelocities=True, getEnergy=True)
    return (state.getPositions(asNumpy=True)._value, state.getVelocities(asNumpy=True)._value,
            state.getPotentialEnergy()._value + state.getKineticEnergy()._value)


@pytest.mark.parametrize("speed", [0.05, 1.0])  # at 1, the list is built anew on the way
def test_threads_give_the_same_trajectory_to_the_bit(knobs, speed):
    packing = g.hexagonal(60, 10, orientation="layers", mass_disorder=0.1, seed=1)
    runs = {}
    for loop in ("scalar", "lanes"):
        for threads in (1, 2, 3):
            knobs(loop=loop, grains=1)  # threads even for 600 grains
            runs[loop, threads] = _run(packing, threads, speed)
    x0, v0, e0 = runs["scalar", 1]
    for key, (x, v, e) in runs.items():
        assert np.array_equal(x, x0), key
        assert np.array_equal(v, v0), key


def test_energy_is_conserved_on_threads(knobs):
    packing = PACKINGS["squeezed"]
    knobs(grains=1)
    for threads in (1, 2):
        simulation = g.make_simulation(packing, dt=0.002, platform="Reference", threads=threads,
                                       integrator="velocity-verlet", contact_force="plugin")
        rng = np.random.default_rng(2)
        g.set_velocities(simulation, rng.normal(0, 0.05, (packing.n, 2)))

        def energy():
            state = simulation.context.getState(getEnergy=True)
            return state.getPotentialEnergy()._value + state.getKineticEnergy()._value

        before = energy()
        simulation.step(2000)
        assert abs(energy() - before) < 1e-4 * before, threads


@pytest.mark.parametrize("threads", [1, 2])
def test_one_call_of_many_steps_is_the_steps_one_call_at_a_time(knobs, threads):
    # inside one call, a step's closing kick goes with the next step's opening kick and
    # drift in one loop (GranularVerletIntegrator::step); a call of one step makes both
    # kicks itself: the same operations on each grain, so the same bits
    packing = g.hexagonal(60, 10, orientation="layers", mass_disorder=0.1, seed=1)
    knobs(grains=1)
    ends = []
    for calls, steps in ((1, 120), (120, 1)):
        simulation = g.make_simulation(packing, dt=0.005, platform="Reference", threads=threads,
                                       integrator="velocity-verlet", contact_force="plugin")
        g.set_velocities(simulation, g.impulse_velocities(packing, 1.0))
        for _ in range(calls):
            simulation.integrator.step(steps)
        state = simulation.context.getState(getPositions=True, getVelocities=True)
        ends.append((state.getPositions(asNumpy=True)._value,
                     state.getVelocities(asNumpy=True)._value))
    (x_one, v_one), (x_many, v_many) = ends
    assert np.array_equal(x_one, x_many)
    assert np.array_equal(v_one, v_many)


def test_grains_many_boxes_away_get_their_minimum_images(knobs):
    # the positions are not wrapped: grains that have crossed the periodic box many times
    # (beyond the list's near images, 8 boxes) still meet their neighbours through the
    # minimum image; the forces are those of the wrapped packing (to the round-off of
    # positions tens of boxes out)
    packing = PACKINGS["squeezed"]
    rng = np.random.default_rng(7)
    far = packing.positions + packing.box * rng.integers(-30, 31, (packing.n, 2))
    moved = g.Packing(far, packing.radii, packing.masses, packing.box, packing.periodic)
    _, expected, largest = _all_pairs(packing)
    for threads in (1, 2):
        knobs(grains=1)
        _, forces = _plugin(moved, threads)
        np.testing.assert_allclose(forces, expected, rtol=0, atol=1e-8 * largest)
