"""Each reporter's numbers against a direct computation from getState at the same step."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.law.integrators import velocity_lag
from openmm_granular.engine.reports.observables import stress_tensor
from openmm_granular.engine.runfile.writer import MemoryWriter
from openmm_granular.engine.reports.state import read_state


def _moving_simulation(packing, steps=300, seed=0, platform="Reference"):
    sim = g.make_simulation(packing, dt=0.005, platform=platform)
    rng = np.random.default_rng(seed)
    g.set_velocities(sim, 0.05 * rng.standard_normal((packing.n, 2)))
    sim.step(steps)
    return sim


def _raw(sim):
    """Synchronous positions, velocities, potential energy: by hand from one State."""
    state = sim.context.getState(getPositions=True, getVelocities=True, getForces=True,
                                 getEnergy=True)
    x = state.getPositions(asNumpy=True)._value[:, :2]
    f = state.getForces(asNumpy=True)._value[:, :2]
    m = np.array([sim.system.getParticleMass(i)._value for i in range(sim.system.getNumParticles())])
    lag = velocity_lag(sim.integrator)  # dt/2 for leapfrog, 0 for velocity Verlet
    v = state.getVelocities(asNumpy=True)._value[:, :2] + lag * f / m[:, None]
    return state, x, v, m, state.getPotentialEnergy()._value


def test_pair_energies_equal_openmm_to_round_off():
    for packing in (g.hexagonal(20, 4, mass_disorder=0.1, seed=1), g.chain(20),
                    g.hexagonal(8, 6, periodic_x=True)):
        sim = _moving_simulation(packing)
        snap = read_state(sim)
        _, energy, force = snap.pairs
        assert snap.potential_energy > 0
        np.testing.assert_allclose(energy.sum(), snap.potential_energy, rtol=1e-13)
        # pair forces summed per grain give OpenMM's forces
        contacts = snap.pairs[0]
        per_grain = np.zeros_like(snap.forces)
        np.add.at(per_grain, contacts.j, force)
        np.add.at(per_grain, contacts.i, -force)
        np.testing.assert_allclose(per_grain, snap.forces, rtol=0, atol=1e-12 * np.abs(force).max())


def test_binned_velocity_reporter_matches_direct_bin_means():
    p = g.hexagonal(16, 6, mass_disorder=0.2, seed=3, periodic_x=True)
    sim = _moving_simulation(p)
    bins = g.Bins(0.0, 1.3, int(np.ceil(p.box[0] / 1.3)))
    writer = MemoryWriter()
    reporter = g.BinnedVelocityReporter(writer, 1, bins)
    state, x, v, m, pe = _raw(sim)
    reporter.report(sim, state)
    row = {k: a[0] for k, a in writer.arrays()["bins"].items()}
    c = p.contacts()  # the periodic packing's own geometry equals OpenMM's here
    c = g.find_contacts(x, p.radii, p.box, p.periodic)
    per_grain = np.zeros(p.n)
    e = g.hertz_energy(c.distance, c.sigma)
    for a, b, ei in zip(c.i, c.j, e):
        per_grain[a] += ei / 2
        per_grain[b] += ei / 2
    for k in range(bins.count):
        inside = (x[:, 0] >= k * 1.3) & (x[:, 0] < (k + 1) * 1.3)
        assert row["count"][k] == inside.sum()
        if inside.any():
            np.testing.assert_allclose(row["vx"][k], v[inside, 0].mean(), rtol=1e-12)
            np.testing.assert_allclose(row["vy"][k], v[inside, 1].mean(), rtol=1e-12)
            np.testing.assert_allclose(row["kinetic_bin"][k],
                                       0.5 * (m[inside] * (v[inside] ** 2).sum(1)).sum(), rtol=1e-12)
            np.testing.assert_allclose(row["potential_bin"][k], per_grain[inside].sum(),
                                       rtol=1e-10, atol=1e-18)
    np.testing.assert_allclose(row["potential_bin"].sum(), pe, rtol=1e-12)


def test_current_density_reporter_matches_a_direct_sum():
    p = g.hexagonal(16, 6, mass_disorder=0.2, seed=3, periodic_x=True)
    sim = _moving_simulation(p)
    writer = MemoryWriter()
    reporter = g.CurrentDensityReporter(writer, 1, p.box[0], 6)
    state, x, v, m, _ = _raw(sim)
    reporter.report(sim, state)
    j = writer.arrays()["currents"]["j"][0]
    for n in (1, 2, 6):
        k = 2 * np.pi * n / p.box[0]
        direct = [sum(v[i, a] * np.exp(1j * k * x[i, 0]) for i in range(p.n)) / np.sqrt(p.n)
                  for a in range(2)]
        np.testing.assert_allclose(j[n - 1], direct, rtol=1e-12)


def test_plane_wave_gives_one_fourier_peak():
    p = g.hexagonal(16, 6, periodic_x=True)
    k3 = 2 * np.pi * 3 / p.box[0]
    v = np.column_stack([0.01 * np.cos(k3 * p.positions[:, 0]), np.zeros(p.n)])
    sim = g.make_simulation(p, dt=0.005, platform="Reference")
    g.set_velocities(sim, v)
    writer = MemoryWriter()
    g.CurrentDensityReporter(writer, 1, p.box[0], 6).report(sim, sim.context.getState(
        getPositions=True, getVelocities=True, getForces=True, getEnergy=True))
    power = np.abs(writer.arrays()["currents"]["j"][0, :, 0]) ** 2
    assert np.argmax(power) == 2 and power[2] > 1e12 * np.delete(power, 2).max()
    # |j| = N^{-1/2} Σ 0.01 cos² = 0.005 √N
    np.testing.assert_allclose(np.sqrt(power[2]), 0.005 * np.sqrt(p.n), rtol=1e-12)


def test_stress_of_three_grains_by_hand():
    # grains 0-1 overlap along x by 0.02, grains 1-2 along y by 0.01; open 10×10 box
    pos = np.array([[2.0, 2.0], [2.98, 2.0], [2.98, 2.99]])
    p = g.Packing(pos, [0.5, 0.5, 0.5], [1.0, 2.0, 1.5], [10.0, 10.0], (False, False))
    v = np.array([[0.1, 0.0], [0.0, -0.2], [0.05, 0.05]])
    sim = g.make_simulation(p, dt=0.001, platform="Reference")
    g.set_velocities(sim, v)
    writer = MemoryWriter()
    reporter = g.ThermoReporter(writer, 1, p)
    reporter.report(sim, sim.context.getState(getPositions=True, getVelocities=True,
                                              getForces=True, getEnergy=True))
    row = {k: a[0] for k, a in writer.arrays()["thermo"].items()}
    f01, f12 = 2.5 * 0.02**1.5, 2.5 * 0.01**1.5  # |F| = 2.5 δ^{3/2}
    area = 100.0
    contact = np.array([[0.98 * f01, 0.0], [0.0, 0.99 * f12]]) / area  # r_ij ⊗ f_ij
    kinetic = np.array([[1 * 0.01 + 1.5 * 0.0025, 1.5 * 0.0025],
                        [1.5 * 0.0025, 2 * 0.04 + 1.5 * 0.0025]]) / area
    np.testing.assert_allclose(row["stress_contact"], contact, rtol=1e-12)
    np.testing.assert_allclose(row["stress_kinetic"], kinetic, rtol=1e-12)
    np.testing.assert_allclose(row["pressure"], 0.5 * np.trace(contact + kinetic), rtol=1e-12)
    assert row["contact_number"] == pytest.approx(2 * 2 / 3)
    np.testing.assert_allclose(row["potential"], 0.02**2.5 + 0.01**2.5, rtol=1e-12)
    np.testing.assert_allclose(row["momentum"], (p.masses[:, None] * v).sum(0), rtol=1e-12)
    np.testing.assert_allclose(row["max_overlap"], 0.02, rtol=1e-9)


def test_stress_function_is_symmetric_for_central_forces():
    p = g.hexagonal(8, 6, periodic_x=True)
    rng = np.random.default_rng(2)
    c = g.find_contacts(p.positions + 0.02 * rng.standard_normal((p.n, 2)), p.radii, p.box,
                        p.periodic)
    law = g.ContactLaw(p.radii, 1.0, 2.5, True)
    _, force = law.pair_terms(c)
    _, contact = stress_tensor(np.zeros((p.n, 2)), p.masses, c, force, 1.0)
    np.testing.assert_allclose(contact, contact.T, rtol=1e-12)
    assert np.trace(contact) > 0  # repulsion: positive pressure


def test_trajectory_reporter_is_read_by_mdtraj_with_synchronous_velocities(tmp_path):
    import mdtraj
    from mdtraj.formats import HDF5TrajectoryFile

    p = g.hexagonal(12, 4)
    run = g.run_impulse(p, 0.01, steps=200, interval=100, platform="Reference",
                        trajectory=tmp_path / "traj.h5")
    traj = mdtraj.load(str(tmp_path / "traj.h5"))
    assert traj.n_atoms == p.n and traj.n_frames == 2
    np.testing.assert_allclose(traj.xyz[:, :, 2], 0.0)
    with HDF5TrajectoryFile(str(tmp_path / "traj.h5")) as f:
        frames = f.read()
    # bin means of the stored velocities are the bins stream's (synchronous) v_x
    v = frames.velocities[-1, :, 0]
    x = frames.coordinates[-1, :, 0]
    _, mean = run.bins.average(x, v)
    np.testing.assert_allclose(np.nan_to_num(mean), np.nan_to_num(run.streams["bins"]["vx"][-1]),
                               rtol=0, atol=1e-7 * 0.01)


@pytest.mark.parametrize("kwargs, message", [
    (dict(interval=0), "interval=0 must be an integer >= 1"),
    (dict(thermo_interval=-5), "thermo_interval=-5"),
    (dict(bin_width=1000.0), "wider than the box"),
    (dict(n_max=0), "n_max=0 must be an integer >= 1"),
    (dict(n_max=40), "beyond the Nyquist limit"),
])
def test_bad_reporter_input_fails_before_any_file(kwargs, message, tmp_path):
    p = g.hexagonal(30, 4)
    out = tmp_path / "r.h5"
    with pytest.raises(ValueError, match=message):
        g.run_impulse(p, 0.01, steps=10, platform="Reference", output=out, **kwargs)
    assert not out.exists()


def test_existing_output_is_never_overwritten(tmp_path):
    p = g.hexagonal(10, 4)
    out = tmp_path / "r.h5"
    out.write_bytes(b"precious")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        g.run_impulse(p, 0.01, steps=10, platform="Reference", output=out)
    assert out.read_bytes() == b"precious"


def test_xarray_view_of_a_run(tmp_path):
    xr = pytest.importorskip("xarray")
    p = g.hexagonal(20, 4, periodic_x=True)
    g.run_impulse(p, 0.01, steps=200, interval=50, n_max=5, platform="Reference",
                  output=tmp_path / "r.h5")
    run = g.load_run(tmp_path / "r.h5")
    ds = g.engine.to_xarray(run, "currents")
    assert isinstance(ds, xr.Dataset) and ds["j"].dims == ("time", "k", "axis")
    np.testing.assert_allclose(ds["k"], 2 * np.pi * np.arange(1, 6) / p.box[0])
    assert g.engine.to_xarray(run, "bins")["vx"].dims == ("time", "bin")


def test_current_densities_match_the_definition():
    """j_α(k) = N^{-1/2} Σ_i v_iα e^{i k x_i}: the compiled recurrence for k_n = n k_1 and
    the general path both equal the sum written out."""
    from openmm_granular.engine.reports.observables import current_densities, wavenumbers

    rng = np.random.default_rng(4)
    x = rng.uniform(-30.0, 230.0, (3000, 2))  # unwrapped beyond the box too
    v = rng.normal(size=(3000, 2))
    k = wavenumbers(200.0, 48)
    direct = np.exp(1j * np.outer(k, x[:, 0])) @ v / np.sqrt(3000)
    np.testing.assert_allclose(current_densities(x, v, k), direct, rtol=0, atol=1e-12)
    odd = k[[0, 3, 4, 10]]  # not n k_1: the general path
    np.testing.assert_allclose(current_densities(x, v, odd), direct[[0, 3, 4, 10]],
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("host", [True, False], ids=["host read", "State"])
def test_velocity_verlet_reports_need_no_forces_and_equal_leapfrogs(host, monkeypatch,
                                                                   streaming_reporters):
    """With velocity Verlet the reporters' States carry no forces (none are needed for
    v(t)), and nothing at all where the reports are read from the context's arrays; every
    stream equals the leapfrog run's to the round-off of the two schemes."""
    from openmm_granular.engine.reports import native_reads
    from openmm_granular.engine.reports.state import reads_host

    monkeypatch.setattr(native_reads, "ENABLED", host)
    packing = g.hexagonal(30, 6, mass_disorder=0.1, seed=4, periodic_x=True)
    streams = {}
    for integrator in ("verlet", "velocity-verlet"):
        sim = g.make_simulation(packing, dt=0.005, platform="Reference", integrator=integrator)
        g.set_velocities(sim, g.impulse_velocities(packing, 0.05))
        writer = MemoryWriter()
        reporters = streaming_reporters(writer, packing, g.Bins.for_packing(packing), 20, 10, 6)
        for reporter in reporters:
            wants = set(reporter.describeNextReport(sim)["include"])
            if reads_host(sim):
                assert wants == set()
            else:
                assert ("forces" in wants) == (integrator == "verlet")
        sim.reporters.extend(reporters)
        sim.step(400)
        streams[integrator] = writer.arrays()
    for stream, columns in streams["verlet"].items():
        for column, value in columns.items():
            got = streams["velocity-verlet"][stream][column]
            scale = np.nanmax(np.abs(value)) if np.isfinite(value).any() else 0.0
            tolerance = 1e-12 if column == "drift" else 1e-9 * scale
            np.testing.assert_allclose(got, value, rtol=0, atol=tolerance,
                                       err_msg=f"{stream}/{column}")


def test_bins_of_a_periodic_box_fold_x_as_openmm_wraps_it():
    """The reporters ask OpenMM for unwrapped positions; the bins fold x into the box
    themselves: the counts and means equal those of OpenMM's wrapped positions after the
    grains have drifted across the boundary."""
    packing = g.hexagonal(16, 4, mass_disorder=0.1, seed=2, periodic_x=True)
    sim = g.make_simulation(packing, dt=0.01, platform="Reference")
    drift = np.zeros((packing.n, 2))
    drift[:, 0] = 0.5  # every grain 0.5 σ/τ to the right: the lattice slides as a whole
    g.set_velocities(sim, drift)
    sim.step(1500)  # 7.5 σ: half the grains cross x = L_x
    bins = g.Bins.for_packing(packing)
    writer = MemoryWriter()
    reporter = g.BinnedVelocityReporter(writer, 1, bins)
    reporter.declare()
    assert reporter.describeNextReport(sim)["periodic"] is False
    sim.reporters.append(reporter)
    sim.step(1)
    row = {k: a[0] for k, a in writer.arrays()["bins"].items()}
    wrapped = sim.context.getState(getPositions=True, enforcePeriodicBox=True)
    x = wrapped.getPositions(asNumpy=True)._value[:, 0]
    unwrapped = sim.context.getState(getPositions=True).getPositions(asNumpy=True)._value
    assert unwrapped[:, 0].max() > packing.box[0]  # they did cross
    count, _ = bins.average(x, np.ones(packing.n))
    assert row["count"].tolist() == count.tolist()
    assert row["count"].sum() == np.count_nonzero((x >= bins.origin)
                                                  & (x < bins.origin + bins.count * bins.width))
