"""Reports read from the plugin's arrays (``engine.native_reads``) against an OpenMM State.

Every stream of the reporters on this path is compared with the numpy path in
``test_fastpath.py``; here one read at a time, both integrators, open and periodic, one
and two threads of the pair loop, and the trajectory, which a read must not change.
"""

import numpy as np
import openmm
import pytest

import openmm_granular as g
from openmm_granular.engine.reports import native_reads
from openmm_granular.engine.law import plugin
from openmm_granular.engine.runfile.writer import MemoryWriter
from openmm_granular.engine.reports.state import read_state, reads_host
from openmm_granular.engine.law.system import build_system


@pytest.fixture(scope="module", autouse=True)
def native():
    try:
        return plugin.load()
    except plugin.PluginUnavailable as error:
        pytest.skip(f"the Hertz plugin is unavailable here: {error}")


def _squeezed(periodic, n=120):
    """A disordered bidisperse packing squeezed by 3 % (overlaps of a few per cent)."""
    p = g.jammed(n, 1e-3, seed=3)
    if periodic:
        return g.Packing(p.positions * 0.97, p.radii, p.masses, p.box * 0.97, (True, True))
    return g.Packing(p.positions * 0.97 + 2.0, p.radii, p.masses, p.box * 0.97 + 4.0,
                     (False, False))


def _moving(packing, integrator, threads=1):
    simulation = g.make_simulation(packing, dt=0.005, platform="Reference",
                                   integrator=integrator, threads=threads)
    rng = np.random.default_rng(1)
    g.set_velocities(simulation, 0.05 * rng.normal(size=(packing.n, 2)))
    return simulation


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("integrator", ["verlet", "velocity-verlet"])
def test_a_host_read_equals_the_read_of_a_state(integrator, periodic, threads):
    packing = _squeezed(periodic)
    simulation = _moving(packing, integrator, threads)
    assert reads_host(simulation)
    simulation.step(37)
    host = read_state(simulation, simulation.context.getState(), contacts=True)
    state = _through_a_state(simulation)
    assert host is not state and host.contact_sums is not None
    assert (host.step, host.time) == (state.step, state.time) == (37, pytest.approx(0.185))
    np.testing.assert_array_equal(host.positions, state.positions)
    np.testing.assert_array_equal(host.box, state.box)
    np.testing.assert_allclose(host.velocities, state.velocities, rtol=1e-15, atol=1e-17)
    np.testing.assert_allclose(host.forces, state.forces, rtol=1e-14,
                               atol=1e-14 * np.abs(state.forces).max())
    for name in ("kinetic_energy", "potential_energy"):
        assert getattr(host, name) == pytest.approx(getattr(state, name), rel=1e-13)
    assert host.max_abs_z == state.max_abs_z == 0.0
    mine, numba = host.sums, state.sums
    assert mine.contacts == numba.contacts > packing.n  # squeezed: more contacts than grains
    assert mine.max_overlap == pytest.approx(numba.max_overlap, rel=1e-13)
    assert mine.max_overlap > 0.01
    np.testing.assert_allclose(mine.particle_energy, numba.particle_energy, rtol=1e-12,
                               atol=1e-15 * numba.particle_energy.max())
    np.testing.assert_allclose(mine.stress_sum, numba.stress_sum, rtol=1e-12,
                               atol=1e-13 * np.abs(numba.stress_sum).max())
    assert mine.particle_energy.sum() == pytest.approx(host.potential_energy, rel=1e-12)
    earlier = simulation.context.getState(getPositions=True, getVelocities=True, getForces=True)
    simulation.step(3)  # a State of an earlier instant is read as that State
    assert read_state(simulation, earlier).step == 37
    without = read_state(simulation, simulation.context.getState())  # no contacts asked
    again = read_state(simulation, simulation.context.getState(), contacts=True)
    assert without.contact_sums is None  # the potential energy is that of the forces:
    assert without.potential_energy == pytest.approx(again.potential_energy, rel=1e-13)
    assert without.sums.contacts == again.sums.contacts  # computed when asked, by numba


@pytest.mark.parametrize("K, alpha", [(2.0, 2.0), (0.5, 3.0)])
def test_the_contact_sums_of_another_law_equal_those_of_a_state(K, alpha):
    """For a law other than Hertz's the plugin's contact pass takes s^(alpha - 1) by pow,
    and scales by K: the same sums as the compiled path's on a State."""
    packing = _squeezed(True)
    simulation = g.make_simulation(packing, dt=0.005, platform="Reference", K=K, alpha=alpha)
    assert reads_host(simulation)
    g.set_velocities(simulation, 0.05 * np.random.default_rng(2).normal(size=(packing.n, 2)))
    simulation.step(20)
    mine = read_state(simulation, simulation.context.getState(), contacts=True)
    numba = _through_a_state(simulation)
    assert mine.sums.contacts == numba.sums.contacts > packing.n
    assert mine.sums.max_overlap == pytest.approx(numba.sums.max_overlap, rel=1e-13)
    np.testing.assert_allclose(mine.sums.particle_energy, numba.sums.particle_energy,
                               rtol=1e-12, atol=1e-15 * numba.sums.particle_energy.max())
    np.testing.assert_allclose(mine.sums.stress_sum, numba.sums.stress_sum, rtol=1e-12,
                               atol=1e-13 * np.abs(numba.sums.stress_sum).max())
    assert mine.sums.particle_energy.sum() == pytest.approx(mine.potential_energy, rel=1e-12)
    assert mine.potential_energy == pytest.approx(numba.potential_energy, rel=1e-12)


def _through_a_state(simulation):
    """The current instant read from a full State, on the compiled path."""
    native_reads.ENABLED = False
    try:
        return read_state(simulation)
    finally:
        native_reads.ENABLED = True


@pytest.mark.parametrize("integrator", ["verlet", "velocity-verlet"])
def test_the_current_instant_is_read_from_the_context_where_it_can(integrator):
    """read_state(simulation) reads the context's arrays (positions, synchronous velocities,
    both energies: a State's numbers); velocity Verlet after new positions has no forces at
    hand there, and takes a State."""
    simulation = _moving(_squeezed(True), integrator)
    simulation.step(11)
    host, state = read_state(simulation), _through_a_state(simulation)
    assert host.contact_sums is None and host.step == state.step == 11
    np.testing.assert_array_equal(host.positions, state.positions)
    np.testing.assert_allclose(host.velocities, state.velocities, rtol=1e-15, atol=1e-17)
    for name in ("kinetic_energy", "potential_energy"):
        assert getattr(host, name) == pytest.approx(getattr(state, name), rel=1e-13)
    positions = simulation.context.getState(getPositions=True).getPositions(asNumpy=True)
    simulation.context.setPositions(positions * 1.001)  # the forces at hand are stale now
    moved = read_state(simulation)
    assert np.isfinite(moved.potential_energy) and np.all(np.isfinite(moved.forces))
    assert moved.potential_energy == pytest.approx(_through_a_state(simulation).potential_energy,
                                                   rel=1e-13)


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("integrator", ["verlet", "velocity-verlet"])
def test_currents_from_the_context_equal_those_of_a_state(integrator, periodic):
    """The plugin's j(k) (quarter-turn-and-series phases, recurrence over n in lanes) equals the
    numba path's on the State's snapshot; wavenumbers that are not n k_1 go that path."""
    from openmm_granular.engine.reports.observables import current_densities, wavenumbers
    from openmm_granular.engine.reports.state import read_currents

    packing = _squeezed(periodic)
    simulation = _moving(packing, integrator)
    simulation.step(23)
    k = wavenumbers(packing.box[0], 12)
    step, time, j = read_currents(simulation, simulation.context.getState(), k)
    snap = read_state(simulation)
    expected = current_densities(snap.positions, snap.velocities, k)
    assert (step, time) == (snap.step, snap.time) == (23, pytest.approx(0.115))
    assert np.abs(expected).max() > 0.01
    np.testing.assert_allclose(j, expected, rtol=0, atol=1e-13 * np.abs(expected).max())
    odd = k[[0, 2, 5]]  # not n k_1: through read_state and the matrix of exponentials
    _, _, j_odd = read_currents(simulation, simulation.context.getState(), odd)
    np.testing.assert_allclose(j_odd, expected[[0, 2, 5]], rtol=0,
                               atol=1e-13 * np.abs(expected).max())


@pytest.mark.filterwarnings("ignore:largest overlap")  # squeezed by 3 %: overlaps ~ 0.1
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("integrator", ["verlet", "velocity-verlet"])
def test_host_reports_leave_the_trajectory_unchanged(integrator, threads, streaming_reporters):
    """A report's force evaluation (with the contact sums) is the one the next step reuses:
    the run with the reporters is the run without them, to the bit."""
    packing = _squeezed(True)
    runs = []
    for with_reports in (False, True):
        simulation = _moving(packing, integrator, threads)
        if with_reports:
            writer = MemoryWriter()
            reporters = streaming_reporters(writer, packing, g.Bins.covering(packing), 7, 3, 4)
            for reporter in reporters:
                assert reporter.describeNextReport(simulation)["include"] == []
            simulation.reporters.extend(reporters)
        simulation.step(200)
        state = simulation.context.getState(getPositions=True, getVelocities=True)
        runs.append(np.hstack([state.getPositions(asNumpy=True)._value,
                               state.getVelocities(asNumpy=True)._value]))
    assert np.array_equal(runs[0], runs[1])
    assert len(writer.arrays()["thermo"]["step"]) == 200 // 7
    assert np.abs(writer.arrays()["thermo"]["drift"]).max() < 1e-4  # E conserved


def test_where_the_host_read_does_not_apply_reports_go_through_a_state(monkeypatch):
    packing = g.hexagonal(10, 4, mass_disorder=0.1, seed=1)
    custom = g.make_simulation(packing, dt=0.01, platform="Reference", contact_force="custom")
    cpu = g.make_simulation(packing, dt=0.01, platform="CPU", contact_force="plugin")
    system, topology = build_system(packing, contact_force="plugin")
    system.addForce(openmm.CMMotionRemover())  # a second force: the sums would be partial
    two = openmm.app.Simulation(topology, system, plugin.verlet_integrator(0.01),
                                openmm.Platform.getPlatformByName("Reference"))
    for simulation in (custom, cpu, two):
        assert native_reads.host_reader(simulation) is None and not reads_host(simulation)
    plain = g.make_simulation(packing, dt=0.01, platform="Reference")
    assert reads_host(plain)
    monkeypatch.setattr(native_reads, "ENABLED", False)
    assert not reads_host(plain)
    reporter = g.CurrentDensityReporter(MemoryWriter(), 5, packing.box[0], 2)
    assert "positions" in reporter.describeNextReport(plain)["include"]


def test_the_plugin_refuses_a_read_it_cannot_make():
    """An integrator that is not the plugin's is refused with a reason, not read."""
    unbound = plugin.verlet_integrator(0.01)
    verlet = plugin.native_verlet(unbound)
    if verlet is None:
        pytest.skip(f"the plugin's Python wrapper is not built here ({plugin.status()})")
    assert "not bound to a context" in verlet.reportUnavailable()
    with pytest.raises(openmm.OpenMMException, match="not bound to a context"):
        verlet.readReport(False, *(np.empty((0, 2)),) * 3, None, np.empty(23))
    assert plugin.native_verlet(openmm.VerletIntegrator(0.01)) is None


def _streamed_run(packing, integrator, chunks, block=None, streams=("currents",)):
    """A run's streams (every 5 steps; the currents with n_max = 6), each row at its step or
    taken in the steps in ``block`` s, stepped in ``chunks``, then drained: the streams, the
    final positions and velocities, the steps of the first reporter's calls, and which
    reporters sampled."""
    from openmm_granular.engine.reports.reporters import drain

    simulation = _moving(packing, integrator)
    writer = MemoryWriter()
    make = {"bins": lambda: g.BinnedVelocityReporter(writer, 5, g.Bins.covering(packing, 1.0),
                                                     block=block),
            "thermo": lambda: g.ThermoReporter(writer, 5, packing, block=block),
            "currents": lambda: g.CurrentDensityReporter(writer, 5, packing.box[0], 6,
                                                         bin_width=0.5, block=block)}
    reporters = [make[name]() for name in streams]
    for reporter in reporters:
        reporter.declare()
        simulation.reporters.append(reporter)
    calls = []
    report = reporters[0].report
    reporters[0].report = lambda sim, state: (calls.append(sim.currentStep), report(sim, state))
    for steps in chunks:
        simulation.step(steps)
    drain(simulation)
    state = simulation.context.getState(getPositions=True, getVelocities=True)
    final = np.hstack([state.getPositions(asNumpy=True)._value,
                       state.getVelocities(asNumpy=True)._value])
    return writer.arrays(), final, calls, [bool(r._sampler) for r in reporters]


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("integrator", ["verlet", "velocity-verlet"])
def test_currents_sampled_inside_the_steps_equal_those_reported_at_each_interval(
        integrator, periodic):
    """With a block, the integrator takes the rows in its steps and OpenMM calls the reporter
    once a block: the same rows to the bit (steps, times, j), the same trajectory, whatever
    the chunks of ``simulation.step`` (ending on a sampled step or not)."""
    packing = _squeezed(periodic)
    chunks = (37, 100, 263, 5, 95)  # 500 steps
    each, final_each, calls_each, _ = _streamed_run(packing, integrator, chunks)
    block, final_block, calls_block, _ = _streamed_run(packing, integrator, chunks, block=50)
    each, block = each["currents"], block["currents"]
    assert each["step"].tolist() == list(range(5, 501, 5)) == block["step"].tolist()
    for column in ("time", "j"):
        np.testing.assert_array_equal(block[column], each[column])
    assert np.array_equal(final_block, final_each)
    assert np.abs(each["j"]).max() > 1e-3
    assert len(calls_each) == 100 and calls_block == list(range(50, 501, 50)) + [500]  # drain


def test_a_second_sampler_the_host_read_off_and_a_full_one(monkeypatch):
    """A second blocked reporter on the same integrator samples too, and one with the host
    read off reports each row at its step (the same rows); rows nobody takes are not
    dropped silently."""
    packing = _squeezed(True)
    simulation = _moving(packing, "verlet")
    writers = [MemoryWriter(), MemoryWriter()]
    for writer in writers:
        reporter = g.CurrentDensityReporter(writer, 5, packing.box[0], 3, bin_width=0.5,
                                            block=20)
        reporter.declare()
        simulation.reporters.append(reporter)
    first, second = simulation.reporters
    assert first.describeNextReport(simulation)["steps"] == 20  # samples
    assert second.describeNextReport(simulation)["steps"] == 20  # a sampler of its own
    simulation.step(40)
    rows = [w.arrays()["currents"] for w in writers]
    assert rows[0]["step"].tolist() == rows[1]["step"].tolist() == [5, 10, 15, 20, 25, 30, 35, 40]
    np.testing.assert_array_equal(rows[0]["j"], rows[1]["j"])
    monkeypatch.setattr(native_reads, "ENABLED", False)
    assert first.describeNextReport(simulation)["steps"] == 5  # through a State now
    simulation.step(10)
    monkeypatch.setattr(native_reads, "ENABLED", True)
    assert writers[0].arrays()["currents"]["step"].tolist()[-2:] == [45, 50]
    alone = g.make_simulation(packing, dt=0.005, platform="Reference")
    reader = native_reads.host_reader(alone)
    sampler = reader.sample_currents(0.5, 3, 5, 2)
    alone.step(16)  # rows at 5 and 10 kept, 15 has no room
    with pytest.raises(RuntimeError, match="left rows out"):
        sampler.take()
    with pytest.raises(ValueError, match=r"block=30 must be a multiple of interval=20"):
        g.CurrentDensityReporter(MemoryWriter(), 20, packing.box[0], 3, block=30)


@pytest.mark.filterwarnings("ignore:largest overlap")  # squeezed by 3 %: δ/σ up to ~0.1
@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("integrator", ["verlet", "velocity-verlet"])
def test_bins_and_thermo_sampled_inside_the_steps_equal_those_reported_at_each_interval(
        integrator, periodic):
    """The bins and thermo rows taken in the integrator's steps (one contact pass a step
    shared by both samplers) are those of a read at each interval, to the bit, column by
    column, and the trajectory is the same, whatever the chunks of ``simulation.step``."""
    packing = _squeezed(periodic)
    chunks = (37, 100, 263, 5, 95)
    streams = ("bins", "thermo", "currents") if periodic else ("bins", "thermo")
    each, final_each, _, sampled_each = _streamed_run(packing, integrator, chunks, None, streams)
    block, final_block, _, sampled_block = _streamed_run(packing, integrator, chunks, 50, streams)
    assert not any(sampled_each) and all(sampled_block)
    assert each.keys() == block.keys() == ({"bins", "thermo", "currents"} if periodic
                                           else {"bins", "thermo"})
    for stream, columns in each.items():
        assert columns["step"].tolist() == list(range(5, 501, 5))
        for name, values in columns.items():
            np.testing.assert_array_equal(block[stream][name], values, err_msg=f"{stream}/{name}")
    assert np.array_equal(final_block, final_each)
    thermo, profile = each["thermo"], each["bins"]
    assert thermo["contact_number"].min() > 2 and thermo["potential"].min() > 0  # squeezed
    assert np.abs(thermo["drift"]).max() < 1e-3
    assert profile["potential_bin"].max() > 0 and np.nanmax(np.abs(profile["vx"])) > 1e-3


def test_a_blocked_thermo_stops_at_the_row_whose_grain_left_the_domain():
    """Blocked, the DomainError comes at the block's report, after the same rows as each
    row at its step: none after the first row with a grain outside."""
    from openmm_granular.engine.reports.reporters import DomainError

    packing = g.hexagonal(10, 4)
    rows = []
    for block in (None, 100):
        simulation = g.make_simulation(packing, dt=0.01, platform="Reference")
        velocities = np.zeros((packing.n, 2))
        velocities[np.argmax(packing.positions[:, 0])] = (5.0, 0.0)  # the last grain leaves
        g.set_velocities(simulation, velocities)
        writer = MemoryWriter()
        reporter = g.ThermoReporter(writer, 10, packing, block=block)
        reporter.declare()
        simulation.reporters.append(reporter)
        with pytest.raises(DomainError, match="left the open x domain"):
            simulation.step(400)
        assert bool(reporter._sampler) == (block is not None)
        rows.append(writer.arrays()["thermo"])
    assert rows[0]["step"].tolist() == rows[1]["step"].tolist()
    assert 10 < rows[0]["step"][-1] < 400
    for name, values in rows[0].items():
        np.testing.assert_array_equal(rows[1][name], values, err_msg=name)
