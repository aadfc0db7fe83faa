"""Newtonian dynamics: energy and momentum conservation, planar motion, synchronous velocities."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.reports.state import read_state

U_P = 0.01


def _front(run):
    """Position of the largest bin-averaged v_x in the last report, in σ."""
    bins = run.streams["bins"]
    return run.bins.centers[np.nanargmax(bins["vx"][-1])]


def test_energy_conserved_over_a_100_grain_crossing_at_default_dt(double_platform):
    # hexagonal, ε = 0.1: the soliton crosses >100 grains (layers) at the default time step
    p = g.hexagonal(140, 4, mass_disorder=0.1, seed=1)
    run = g.run_impulse(p, U_P, duration=200.0, interval=200, **double_platform)
    crossed = (_front(run) - p.positions[:, 0].min()) / g.engine.model.lattices.LAYER_SPACING
    assert crossed > 100
    assert run.energy_drift < 1e-5, run.summary()
    np.testing.assert_array_equal(run.streams["thermo"]["max_abs_z"], 0.0)


def test_energy_error_falls_as_dt_squared(double_platform):
    p = g.hexagonal(40, 4, mass_disorder=0.1, seed=1)
    dt = 4 * g.default_timestep(U_P, p.masses)  # coarse, so the dt error dominates round-off
    errors = [g.run_impulse(p, U_P, dt=dt / f, steps=int(600 * f), interval=int(5 * f),
                            **double_platform).energy_drift for f in (1, 2)]
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.15), errors


def test_cpu_mixed_precision_energy_error_is_bounded():
    # float32 positions resolve an overlap δ ≈ 0.01 at x ≈ 50 σ to ~1e-5/1e-2: the CPU
    # platform's energy error is set by that round-off, not by dt (documented limit)
    p = g.hexagonal(60, 4, mass_disorder=0.1, seed=1)
    run = g.run_impulse(p, U_P, duration=60.0, platform="CPU")
    assert run.energy_drift < 5e-4, run.summary()


@pytest.mark.parametrize("platform", ["Reference", "CPU"])
def test_momentum_conserved_in_a_periodic_packing_and_motion_stays_planar(platform):
    p = g.hexagonal(12, 6, mass_disorder=0.2, seed=4, periodic_x=True)
    rng = np.random.default_rng(1)
    v = 0.02 * rng.standard_normal((p.n, 2))
    sim = g.make_simulation(p, dt=g.default_timestep(0.1, p.masses), platform=platform)
    g.set_velocities(sim, v)
    start = read_state(sim)
    scale = np.abs(p.masses[:, None] * v).sum()  # Σ m|v|, the scale of momentum round-off
    # OpenMM's Verlet update recovers v from position differences, (x' - x)/dt, which
    # rounds at eps·x/dt per step (double); the CPU platform also sums float32 forces
    tolerance = 1e-10 if platform == "Reference" else 1e-6
    collided = False
    for _ in range(20):
        sim.step(100)
        snap = read_state(sim)
        collided |= snap.potential_energy > 0
        assert snap.max_abs_z == 0.0
        np.testing.assert_allclose(snap.momentum, start.momentum, rtol=0, atol=tolerance * scale)
    assert collided


def test_leapfrog_and_velocity_verlet_give_the_same_synchronous_state():
    p = g.hexagonal(30, 4, mass_disorder=0.1, seed=2)
    snaps = {}
    for integrator in ("verlet", "velocity-verlet"):
        sim = g.make_simulation(p, dt=0.01, platform="Reference", integrator=integrator)
        g.set_velocities(sim, g.impulse_velocities(p, U_P))
        sim.step(1500)
        snaps[integrator] = read_state(sim)
    a, b = snaps["verlet"], snaps["velocity-verlet"]
    assert a.potential_energy > 0 and a.time == pytest.approx(b.time)
    # the same trajectory up to the round-off of different operation orders
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.velocities, b.velocities, rtol=0, atol=1e-9 * U_P)
    np.testing.assert_allclose(a.total_energy, b.total_energy, rtol=1e-9)
    # and the synchronisation matters: the half-step lag (dt/2) f/m is far above that
    lag = 0.005 * np.abs(a.forces / p.masses[:, None]).max()
    assert lag > 1e3 * 1e-9 * U_P


def test_initial_velocities_are_synchronous_for_leapfrog_in_a_compressed_packing():
    # with forces present at t = 0, set_velocities must store v(-dt/2) = v(0) - dt/2 f/m
    p = g.Packing([[2.0, 2.0], [2.97, 2.0]], [0.5, 0.5], [1.0, 2.0], [10, 10], (False, False))
    v = np.array([[0.01, 0.0], [-0.02, 0.0]])
    for integrator in ("verlet", "velocity-verlet"):
        sim = g.make_simulation(p, dt=0.01, platform="Reference", integrator=integrator)
        g.set_velocities(sim, v)
        np.testing.assert_allclose(read_state(sim).velocities, v, rtol=0, atol=1e-15)


@pytest.mark.slow
def test_energy_conserved_at_the_papers_size(double_platform):
    # N = 4000 as in the paper (200 layers of 20), ε = 0.1, soliton over 100 grains
    p = g.hexagonal(200, 20, mass_disorder=0.1, seed=11)
    run = g.run_impulse(p, U_P, duration=200.0, interval=500, **double_platform)
    assert (_front(run) - p.positions[:, 0].min()) / g.engine.model.lattices.LAYER_SPACING > 100
    assert run.energy_drift < 1e-5, run.summary()
