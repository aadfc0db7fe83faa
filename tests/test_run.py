"""run_impulse, the run file, the reporters inside a plain Simulation, and the CLI."""

import subprocess
import sys

import h5py
import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.cli import main


def test_run_file_round_trip_matches_memory(tmp_path):
    p = g.hexagonal(20, 4, mass_disorder=0.05, seed=5)
    kwargs = dict(steps=400, interval=50, platform="Reference")
    mem = g.run_impulse(p, 0.01, **kwargs)
    disk = g.run_impulse(p, 0.01, output=tmp_path / "run.h5", **kwargs)
    data = g.load_run(tmp_path / "run.h5")
    for stream in ("bins", "thermo"):
        for col, values in mem.streams[stream].items():
            np.testing.assert_array_equal(values, data[stream][col], err_msg=f"{stream}/{col}")
    assert data["bins"]["vx"].shape == (9, disk.bins.count)
    np.testing.assert_array_equal(data["bins"]["step"], np.arange(0, 401, 50))
    np.testing.assert_array_equal(data["packing"].masses, p.masses)
    assert data["parameters"]["dt_units"] == "tau"
    with h5py.File(tmp_path / "run.h5") as f:  # plain h5py sees units and a chunked layout
        assert f["bins/vx"].chunks is not None and f["bins/vx"].maxshape[0] is None
        assert f["packing/positions"].attrs["units"] == "sigma"
    with pytest.raises(FileExistsError):
        g.run_impulse(p, 0.01, output=tmp_path / "run.h5", **kwargs)


def test_rows_written_a_block_at_a_time_are_the_rows_written_one_by_one(tmp_path):
    from openmm_granular.engine.runfile.writer import MemoryWriter, RunWriter
    rng = np.random.default_rng(3)
    steps, times = np.arange(0, 70, 10), rng.random(7)
    j = rng.normal(size=(7, 3, 2)) + 1j * rng.normal(size=(7, 3, 2))
    columns = dict(step=((), np.int64), time=((), np.float64), j=((3, 2), np.complex128))
    tables = []
    for blocked in (False, True):
        for writer in (MemoryWriter(), RunWriter(tmp_path / f"{blocked}.h5", g.hexagonal(4, 4),
                                                 flush_seconds=0)):
            writer.declare("currents", **columns)
            writer.start()
            if blocked:  # an empty block, a block of 4, a single row, a block of 2
                for a, b in ((0, 0), (0, 4), (4, 5), (5, 7)):
                    writer.extend("currents", step=steps[a:b], time=times[a:b], j=j[a:b])
            else:
                for row in zip(steps, times, j):
                    writer.append("currents", **dict(zip(("step", "time", "j"), row)))
            if isinstance(writer, MemoryWriter):
                tables.append(writer.arrays()["currents"])
            else:
                writer.close()
                tables.append(g.load_run(writer.path)["currents"])
    for table in tables:
        np.testing.assert_array_equal(table["step"], steps)
        np.testing.assert_array_equal(table["time"], times)
        np.testing.assert_array_equal(table["j"], j)
    for writer in (MemoryWriter(), RunWriter(tmp_path / "bad.h5", g.hexagonal(4, 4))):
        writer.declare("currents", **columns)
        writer.start()
        with pytest.raises(ValueError, match=r"different numbers of rows \[2, 3\]"):
            writer.extend("currents", step=steps[:3], time=times[:2], j=j[:3])
        writer.close()


def test_bin_profile_of_the_impulse_and_its_propagation():
    p = g.hexagonal(30, 4)
    run = g.run_impulse(p, 0.01, steps=2000, interval=1000, platform="Reference")
    bins = run.streams["bins"]
    # the default bins (Bins.for_packing): one layer each, so the impulse hits one layer
    np.testing.assert_array_equal(bins["count"][0][:3], [4, 4, 4])
    assert run.bins.width == pytest.approx(np.sqrt(3) / 2)
    np.testing.assert_allclose(bins["vx"][0][0], 0.01)
    np.testing.assert_array_equal(bins["vx"][0][1:][bins["count"][0][1:] > 0], 0.0)
    assert np.nanargmax(bins["vx"][-1]) > 5  # the pulse has moved right
    np.testing.assert_array_equal(np.nan_to_num(bins["vy"]), 0.0)  # uniform layers: exactly 1D (double)
    assert 0.005 < run.max_overlap < 0.1


def test_reporters_work_in_a_plain_simulation_next_to_openmm_and_mdtraj(tmp_path):
    import mdtraj
    from mdtraj.reporters import HDF5Reporter
    from openmm.app import StateDataReporter

    p = g.hexagonal(12, 4)
    sim = g.make_simulation(p, dt=0.01, platform="Reference")
    g.set_velocities(sim, g.impulse_velocities(p, 0.01))
    writer = g.engine.runfile.writer.MemoryWriter()
    sim.reporters += [
        g.BinnedVelocityReporter(writer, 10, g.Bins.covering(p)),
        g.ThermoReporter(writer, 25, p),
        StateDataReporter(str(tmp_path / "log.csv"), 50, step=True, potentialEnergy=True),
        HDF5Reporter(str(tmp_path / "traj.h5"), 50, velocities=True),
    ]
    sim.step(100)
    sim.reporters[-1].close()
    streams = writer.arrays()
    np.testing.assert_array_equal(streams["bins"]["step"], np.arange(10, 101, 10))
    np.testing.assert_array_equal(streams["thermo"]["step"], [25, 50, 75, 100])
    traj = mdtraj.load(str(tmp_path / "traj.h5"))
    assert traj.n_atoms == p.n and traj.n_frames == 2
    np.testing.assert_allclose(traj.xyz[:, :, 2], 0.0)


def test_thermo_reporter_stops_a_run_whose_grain_leaves_the_domain_and_keeps_the_data(tmp_path):
    p = g.chain(5, room=(1.0, 0.2))
    with pytest.raises(g.DomainError, match="left the open x domain"):
        g.run_impulse(p, 0.1, duration=400.0, output=tmp_path / "r.h5", platform="Reference")
    data = g.load_run(tmp_path / "r.h5")
    assert data["thermo"]["time"].size > 2  # the reports before the failure are on disk


def test_overlap_warning_for_a_hard_impact():
    p = g.chain(20)
    with pytest.warns(UserWarning, match="exceeds 0.1"):
        run = g.run_impulse(p, 0.5, steps=3000, platform="Reference")
    assert run.max_overlap > 0.1


def test_cli_impulse_writes_a_run_file_and_summary(tmp_path, capsys):
    out = tmp_path / "cli.h5"
    status = main(["impulse", "--nx", "20", "--ny", "4", "--steps", "300", "--platform",
                   "Reference", "--no-progress", "--out", str(out)])
    assert status == 0
    assert "N=80" in capsys.readouterr().out
    assert g.load_run(out)["thermo"]["step"][-1] == 300
    assert main(["impulse", "--steps", "10", "--out", str(out)]) == 2  # refuses to overwrite
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize("args, speed", [
    # the last bead flies off at 0.99 U_p: with 10 σ of room it left the box at 1154 τ
    (["--packing", "chain", "--n", "40", "--time", "3000"], 0.01),
    # the first layers are kicked back, the last thrown out (with mass disorder)
    (["--nx", "40", "--ny", "8", "--epsilon", "0.2", "--seed", "3", "--time", "6000"], 0.01),
])
def test_cli_impulse_has_room_for_what_its_run_throws_out(tmp_path, args, speed):
    """The room behind the impact and past the far end is 2 U_p × the duration: the
    default run of --nx 2400 --ny 4 stopped at 2136 τ, the first layer out of its 1 σ."""
    out = tmp_path / "r.h5"
    assert main(["impulse", *args, "--platform", "Reference", "--no-progress",
                 "--out", str(out)]) == 0
    run = g.load_run(out)
    assert run.complete
    duration = run.parameters["steps"] * run.parameters["dt"]
    assert run.packing.params["room"] == pytest.approx([2 * speed * duration] * 2, rel=1e-4)
    start, end = run.packing.positions[:, 0], run.final["positions"][:, 0]
    # what it used: the room is at least twice the farthest excursion
    assert max(start.min() - end.min(), end.max() - start.max()) < speed * duration
    # a run short enough for the default room keeps it
    assert main(["impulse", "--nx", "20", "--ny", "4", "--time", "50", "--platform",
                 "Reference", "--no-progress", "--out", str(tmp_path / "short.h5")]) == 0
    assert g.load_run(tmp_path / "short.h5").packing.params["room"] == [1.0, 10.0]


@pytest.mark.parametrize("args, message", [
    (["--platform", "Metal"], "platform 'Metal' is not available"),
    (["--epsilon", "-1"], "--epsilon"),
    (["--orientation", "rows", "--ny", "7"], "ny=7 must be even"),
    (["--dt", "5"], "beyond the stability limit"),
])
def test_cli_bad_input_is_one_line_and_exit_2(args, message, tmp_path, capsys):
    assert main(["impulse", "--out", str(tmp_path / "x.h5"), "--no-progress", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x.h5").exists()


def test_console_script_is_installed():
    result = subprocess.run([sys.executable, "-m", "openmm_granular.cli", "--version"],
                            capture_output=True, text=True)
    assert result.returncode == 0 and g.__version__ in result.stdout


def test_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    code = re.findall(r"```python\n(.*?)```", readme, re.S)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "leading pulse at x =" in out and "nan" not in out
    assert (tmp_path / "run.h5").exists()


def test_cli_resume_of_a_complete_or_missing_run_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert main(["impulse", "--nx", "10", "--ny", "4", "--steps", "50", "--n-max", "3",
                 "--platform", "Reference", "--no-progress", "--out", str(out)]) == 0
    assert g.load_run(out)["currents"]["j"].shape == (51, 3, 2)
    assert main(["resume", str(out), "--no-progress"]) == 2
    assert "complete run" in capsys.readouterr().err
    assert main(["resume", str(tmp_path / "none.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_the_last_state_is_kept_for_follow_up_experiments(tmp_path):
    p = g.hexagonal(20, 4)
    path = tmp_path / "run.h5"
    run = g.run_impulse(p, 0.01, steps=300, interval=100, platform="Reference", output=path)
    data = g.load_run(path)
    assert data["final"]["step"] == 300 == run.final["step"]
    np.testing.assert_array_equal(data["final"]["positions"], run.final["positions"])
    np.testing.assert_array_equal(data["final"]["velocities"], run.final["velocities"])
    # the last bins row is the same instant
    assert data["bins"]["step"][-1] == 300
    assert "final" not in run.streams
    memory = g.run_impulse(p, 0.01, steps=300, interval=100, platform="Reference")
    np.testing.assert_allclose(memory.final["positions"], run.final["positions"])


def test_a_run_file_written_before_the_engines_rooms_loads_and_matches_a_run_today():
    """``tests/data/run-0.1.0-26afb6c.h5`` was written by the package at 26afb6c (before the
    engine was split into rooms): hexagonal(16, 4, mass_disorder=0.05, seed=3), U_p = 0.01,
    400 steps, every 50, Reference, the custom force.  It loads with today's reader, and
    today's run of the same spec gives its streams (OpenMM's custom force on Reference is
    the same code in both)."""
    from pathlib import Path

    old = g.load_run(Path(__file__).parent / "data" / "run-0.1.0-26afb6c.h5")
    assert old.parameters["contact_force"] == "custom"
    packing = g.hexagonal(16, 4, mass_disorder=0.05, seed=3)
    np.testing.assert_array_equal(old.packing.masses, packing.masses)
    new = g.run_impulse(packing, 0.01, steps=400, interval=50, platform="Reference",
                        contact_force="custom")
    for stream in ("bins", "thermo"):
        assert sorted(old.streams[stream]) == sorted(new.streams[stream])
        for name, values in old.streams[stream].items():
            np.testing.assert_allclose(new.streams[stream][name], values, rtol=1e-12,
                                       atol=1e-15, err_msg=f"{stream}/{name}")


def test_a_run_read_back_reports_its_recorded_wall_time_and_a_short_repr(tmp_path):
    """``load_run(...).summary()`` said ``wall=0.0s`` and ``repr(run)`` printed every array
    (85 000 characters for a small run)."""
    path = tmp_path / "run.h5"
    run = g.run_impulse(g.hexagonal(20, 4), 0.01, steps=200, interval=20, n_max=4,
                        platform="Reference", output=path)
    again = g.load_run(path)
    assert run.wall_seconds > 0 and again.wall_seconds == run.wall_seconds
    assert f"wall={run.wall_seconds:.1f}s" in again.summary()
    for r in (run, again, g.run_impulse(g.hexagonal(20, 4), 0.01, steps=200, interval=20,
                                       platform="Reference")):
        text = repr(r)
        assert len(text) < 250 and "array" not in text, text
        assert text.startswith("Run(N=80, complete=True, steps=200, streams={'bins': 11")
    with h5py.File(path, "r+") as f:  # a file that recorded no wall time says nothing
        del f["final"].attrs["wall_seconds"]
    bare = g.load_run(path)
    assert bare.wall_seconds is None and "wall=" not in bare.summary() + repr(bare)


def test_xarray_opens_the_raw_run_file_with_named_dimensions_coordinates_and_units(tmp_path):
    """HDF5 dimension scales label every column's axes, so netCDF readers see the
    streams as they are (the file opened with named dimensions only through to_xarray,
    which dropped the units and gave ``bin`` no coordinate); a resumed file keeps them."""
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf", reason="pip install -e '.[test]' (h5netcdf)")
    path = tmp_path / "run.h5"
    run = g.run_impulse(g.hexagonal(20, 4), 0.01, steps=200, interval=20, n_max=3,
                        platform="Reference", output=path)
    for reopened in (False, True):
        if reopened:  # a resume copies the streams into a new file: the scales anew
            from openmm_granular.engine.runfile.writer import RunWriter
            with h5py.File(path, "r+") as f:  # as if killed before its end
                del f["final"]
                f.attrs["complete"] = False
            RunWriter.reopen(path, {s: 11 for s in run.streams}).close()
        with xr.open_dataset(path, engine="h5netcdf", group="bins") as bins:
            assert bins["vx"].dims == ("time", "bin") and bins.sizes["bin"] == run.bins.count
            np.testing.assert_allclose(bins["bin"], run.bins.centers)
            np.testing.assert_array_equal(bins["time"], run.streams["bins"]["time"])
            assert (bins["vx"].attrs["units"], bins["bin"].attrs["units"],
                    bins["time"].attrs["units"]) == ("sigma/tau", "sigma", "tau")
        with xr.open_dataset(path, engine="h5netcdf", group="thermo") as thermo:
            assert thermo["stress_contact"].dims == ("time", "i", "j")
            assert thermo["momentum"].dims == ("time", "axis")
            assert thermo["total"].attrs["units"] == "K"
        with xr.open_dataset(path, engine="h5netcdf", group="currents") as currents:
            assert currents["j"].dims == ("time", "k", "axis")
            np.testing.assert_array_equal(currents["j"], run.streams["currents"]["j"])
            assert currents["k"].attrs["units"] == "1/sigma"
    # the stream read back holds its columns only: the axes' labels are not columns
    assert sorted(g.load_run(path).streams["bins"]) == sorted(run.streams["bins"])
    for held in (run, g.load_run(path)):  # to_xarray: the same coordinates and units
        bins = g.to_xarray(held, "bins")
        np.testing.assert_allclose(bins["bin"], run.bins.centers)
        assert bins["vx"].attrs["units"] == "sigma/tau" and bins["bin"].attrs["units"] == "sigma"


def test_an_mdtraj_trajectory_has_the_systems_box(tmp_path):
    """Its z length was 0: a zero-volume cell for mdtraj's periodic tools."""
    mdtraj = pytest.importorskip("mdtraj")
    packing = g.hexagonal(10, 4)
    run = g.run_impulse(packing, 0.01, steps=100, interval=50, platform="Reference",
                        trajectory=tmp_path / "trajectory.h5")
    frames = mdtraj.load(str(tmp_path / "trajectory.h5"))
    system = g.make_simulation(packing, dt=run.parameters["dt"],
                               platform="Reference").system
    lengths = [v[i].value_in_unit(v.unit)
               for i, v in enumerate(system.getDefaultPeriodicBoxVectors())]
    np.testing.assert_allclose(frames.unitcell_lengths, [lengths] * frames.n_frames, rtol=1e-6)
    assert np.all(frames.unitcell_volumes > 0)
