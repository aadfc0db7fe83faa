"""Faults and bad input: damaged files, a full disk, sizes that cannot work, racing builds."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import openmm_granular as g
from openmm_granular import cli
from openmm_granular.engine.runfile.integrity import RunFileDamaged, check, salvage


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """A complete run file of a small impulse (written in another process, so that this
    one has never trusted it)."""
    path = tmp_path_factory.mktemp("runs") / "run.h5"
    subprocess.run([sys.executable, "-m", "openmm_granular", "impulse", "--nx", "30", "--ny",
                    "4", "--steps", "400", "--interval", "20", "--platform", "Reference",
                    "--no-progress", "--out", str(path)], check=True, capture_output=True)
    return path


def _damaged(source, target, offset, size):
    if Path(source) != Path(target):
        shutil.copy(source, target)
    with open(target, "r+b") as f:
        f.seek(offset)
        f.write(b"\0" * size)
    return target


def _offset(path, group):
    """The file offset of a group's object header."""
    with h5py.File(path, "r") as f:
        return h5py.h5o.get_info(f[group].id).addr


def test_a_file_whose_metadata_make_hdf5_loop_is_refused_within_seconds(run_file, tmp_path):
    """4 KB of zeros at offset 3000 (the root group's heap): HDF5 spins forever in its first
    attribute read, in C.  The check in a child process names the parts instead."""
    bad = _damaged(run_file, tmp_path / "bad.h5", 3000, 4096)
    # bounded by the check's own time limits (CHECK_SECONDS, then PART_SECONDS per part)
    with pytest.raises(RunFileDamaged, match="did not finish reading it .* loops") as error:
        g.load_run(bad)
    assert set(error.value.parts) >= {"file", "bins", "thermo"}
    # the command line says so too, and exits 2 (the timeout is a safety net only)
    done = subprocess.run([sys.executable, "-m", "openmm_granular", "resume", str(bad)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "is damaged" in done.stderr


def test_a_damaged_stream_is_named_and_the_rest_salvaged(run_file, tmp_path):
    bad = _damaged(run_file, tmp_path / "bad.h5", _offset(run_file, "thermo"), 64)
    with pytest.raises(RunFileDamaged, match=r"thermo: .*Still readable: bins, final, "
                                             r"packing, parameters \(.*salvage"):
        g.load_run(bad)
    copied = salvage(bad, tmp_path / "saved.h5")
    assert set(copied) == {"bins", "final", "packing", "parameters"}
    saved, original = g.load_run(tmp_path / "saved.h5"), g.load_run(run_file)
    assert "thermo" not in saved and not saved.complete
    np.testing.assert_array_equal(saved["bins"]["vx"], original["bins"]["vx"])
    np.testing.assert_array_equal(saved.packing.positions, original.packing.positions)
    assert saved.parameters == original.parameters
    with pytest.raises(FileExistsError):
        salvage(bad, tmp_path / "saved.h5")
    with pytest.raises(ValueError, match="nothing to salvage"):
        salvage(run_file, tmp_path / "again.h5")


def test_truncated_and_foreign_files_are_refused(run_file, tmp_path):
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(run_file.read_bytes()[: run_file.stat().st_size // 2])
    with pytest.raises(RunFileDamaged, match="truncated.h5 is damaged"):
        g.load_run(truncated)
    text = tmp_path / "notes.h5"
    text.write_text("not a run\n")
    with pytest.raises(RunFileDamaged, match="not an HDF5 file"):
        g.load_run(text)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(ValueError, match="not an openmm-granular run file"):
        g.load_run(other)
    with pytest.raises(FileNotFoundError):
        g.load_run(tmp_path / "absent.h5")
    assert cli.main(["resume", str(text)]) == 2


def test_a_checked_file_is_trusted_until_it_changes(run_file, tmp_path, monkeypatch):
    from openmm_granular.engine.runfile import integrity

    copy = tmp_path / "copy.h5"
    shutil.copy(run_file, copy)
    check(copy)
    calls = []
    monkeypatch.setattr(integrity, "_run_child", lambda *a: calls.append(a) or ([], False))
    check(copy)  # unchanged: no child
    assert calls == []
    _damaged(copy, copy, 3000, 16)  # changed: checked again (the stub reports nothing)
    with pytest.raises(RunFileDamaged, match="failed before reading anything"):
        check(copy)
    assert len(calls) == 1


def test_report_names_a_damaged_summary_and_refuses_a_file(tmp_path, capsys):
    folder = tmp_path / "repro" / "fig2a"
    folder.mkdir(parents=True)
    (folder / "fig2a-quick.json").write_text('{"protocol": "fig2a", "quick": tr')
    with pytest.warns(UserWarning, match="fig2a-quick.json is unreadable"):
        assert cli.main(["report", str(tmp_path / "repro")]) == 2  # nothing else to report
    assert "no protocol summaries" in capsys.readouterr().err
    assert cli.main(["report", str(folder / "fig2a-quick.json")]) == 2
    assert "is not a folder" in capsys.readouterr().err


def _mount_small_disk(where, megabytes):
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={megabytes}m", "tmpfs",
                           str(where)], capture_output=True, text=True)
    if done.returncode != 0:
        if os.environ.get("CI"):
            pytest.fail(f"cannot mount a tmpfs in CI: {done.stderr.strip()}")
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")


def test_a_full_disk_stops_the_run_with_a_clear_error_and_resume_finishes_it(tmp_path):
    """A run on a 3 MB filesystem: it stops, naming the full disk; what it flushed stays
    readable; with room made, ``resume`` finishes it (the same steps as a run with space)."""
    disk = tmp_path / "disk"
    _mount_small_disk(disk, 3)
    try:
        filler = disk / "filler"
        out = disk / "run.h5"
        argv = ["impulse", "--nx", "40", "--ny", "4", "--steps", "6000", "--interval", "10",
                "--checkpoint-interval", "1000", "--n-max", "16", "--platform", "Reference",
                "--no-progress", "--out", str(out)]
        filler.write_bytes(b"\0" * (2 * 2**20))  # leave about 1 MB
        done = subprocess.run([sys.executable, "-m", "openmm_granular", *argv],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 1, done.stderr
        assert "No space left on device" in done.stderr or "disk is full" in done.stderr
        assert "reports up to the failure are in" in done.stderr
        kept = g.load_run(out)
        assert not kept.complete and 0 < len(kept["bins"]["step"]) < 601
        assert np.all(np.diff(kept["bins"]["step"]) == 10)
        filler.unlink()  # room again
        assert cli.main(["resume", str(out), "--no-progress"]) == 0
        finished = g.load_run(out)
        assert finished.complete
        np.testing.assert_array_equal(finished["bins"]["step"], np.arange(0, 6001, 10))
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


# --- a real Dask cluster: a scheduler and workers in their own processes ---

def _dask(*args):
    """Start ``dask <args>`` as a process of its own (killed by the test)."""
    command = Path(sys.executable).with_name("dask")
    return subprocess.Popen([str(command), *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(condition, what, processes=(), limit=120.0):
    """Poll ``condition`` (a safety limit only: the test fails, it never hangs)."""
    import time

    deadline = time.monotonic() + limit
    while not condition():
        if time.monotonic() > deadline or any(p.poll() is not None for p in processes):
            pytest.fail(f"{what} did not happen")
        time.sleep(0.1)


def _sweep_spec(out):
    return dict(sweep=dict(out=str(out), seeds=[0, 1, 2]),
                base=dict(packing="hexagonal", nx=60, ny=4, impact_speed=0.01,
                          duration=120.0, platform="Reference", interval=50),
                vary=dict(mass_disorder=[0.1, 0.2]))


def _scheduler():
    address = f"tcp://127.0.0.1:{_free_port()}"
    port = address.rsplit(":", 1)[1]
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard")
    return scheduler, address


def _worker(address):
    return _dask("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard")


def _stop(*processes):
    for p in processes:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=30)


def _complete_runs(out):
    return sorted(p for p in (out / "store" / "run").glob("*-seed*.h5")
                  if ".partial" not in p.name)


@pytest.mark.slow
def test_a_worker_killed_on_a_real_cluster_leaves_every_run_once_and_equal(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; one worker is
    SIGKILLed while both run: every run ends once, complete, equal to an in-process run."""
    import signal
    import threading

    from openmm_granular.workflow.sweep import load_spec, run_task, sweep, tasks

    scheduler, address = _scheduler()
    workers = []
    try:
        _wait(lambda: _connectable(address), "the scheduler listening", [scheduler])
        workers = [_worker(address), _worker(address)]
        out = tmp_path / "k"
        result = {}
        thread = threading.Thread(target=lambda: result.update(
            rows=sweep(_sweep_spec(out), scheduler=address, progress=False)))
        thread.start()
        _wait(lambda: len(list(out.glob("store/run/*.partial.h5"))) >= 2,
              "two runs under way", workers)
        os.kill(workers[0].pid, signal.SIGKILL)
        thread.join(timeout=600)
        assert not thread.is_alive() and "rows" in result
    finally:
        _stop(*workers, scheduler)
    rows = result["rows"]
    assert len(rows) == 6 and len({r["path"] for r in rows}) == 6
    assert [str(p) for p in _complete_runs(out)] == sorted(r["path"] for r in rows)
    assert all(g.load_run(r["path"]).complete for r in rows)
    assert not list(out.rglob("*.partial*"))  # the killed worker's partial was finished
    # a run made on the cluster equals the same run made here
    params, seed, label = tasks(load_spec(_sweep_spec(out)))[0]
    here = run_task(params, seed, label, tmp_path / "here")
    there = g.load_run(next(r["path"] for r in rows if r["label"] == label))
    np.testing.assert_array_equal(g.load_run(here["path"])["bins"]["vx"], there["bins"]["vx"])


def _connectable(address):
    import socket

    host, port = address.removeprefix("tcp://").rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=1):
            return True
    except OSError:
        return False


@pytest.mark.slow
def test_a_scheduler_lost_mid_sweep_is_a_clear_error_and_the_rerun_finishes(tmp_path):
    spec = tmp_path / "spec.toml"
    out = tmp_path / "out"
    spec.write_text('[sweep]\nout = "out"\nseeds = [0, 1, 2]\n[base]\npacking = "hexagonal"\n'
                    'nx = 60\nny = 4\nimpact_speed = 0.01\nduration = 120.0\n'
                    'platform = "Reference"\ninterval = 50\n'
                    '[vary]\nmass_disorder = [0.1, 0.2]\n')
    scheduler, address = _scheduler()
    worker = None
    try:
        _wait(lambda: _connectable(address), "the scheduler listening", [scheduler])
        worker = _worker(address)
        command = [sys.executable, "-m", "openmm_granular", "sweep", str(spec),
                   "--scheduler", address]
        run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
        _wait(lambda: len(_complete_runs(out)) >= 1, "a first complete run", [run])
        scheduler.kill()
        _, err = run.communicate(timeout=300)
        assert run.returncode == 1
        last = err.strip().splitlines()[-1]  # (above it: distributed's own reconnect log)
        assert last.startswith("openmm-granular: error: the sweep lost its Dask scheduler")
        assert "run the sweep again" in last
    finally:
        _stop(*([worker] if worker else []), scheduler)
    kept = _complete_runs(out)
    assert 1 <= len(kept) < 6 and all(g.load_run(p).complete for p in kept)
    stamps = {p: p.stat().st_mtime_ns for p in kept}
    # the rerun, on a cluster of its own: the complete runs reused, the rest made
    again = subprocess.run(command[:-2] + ["--workers", "1"], capture_output=True,
                           text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"({len(kept)} reused" in again.stdout or f"{len(kept)} reused" in again.stdout
    assert len(_complete_runs(out)) == 6
    assert {p: p.stat().st_mtime_ns for p in kept} == stamps


def test_two_processes_building_the_plugin_at_once_both_get_a_working_one(tmp_path):
    """An empty plugin cache, two processes building at the same moment: both load a
    working plugin, and the cache holds one whole library (each build publishes by rename)."""
    if shutil.which("cmake") is None:
        pytest.skip("no cmake: the plugin cannot be built here")
    env = dict(os.environ, GRANULAR_PLUGIN_CACHE=str(tmp_path / "cache"))
    code = ("import numpy as np, openmm_granular as g\n"
            "from openmm_granular.engine.law import plugin\n"
            "plugin.load()\n"
            "run = g.run_impulse(g.hexagonal(20, 4), 0.01, steps=200, platform='Reference',"
            " contact_force='plugin')\n"
            "print(plugin.status()); print(repr(float(run.streams['thermo']['total'][-1])))\n")
    builds = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [b.communicate(timeout=900) for b in builds]
    for b, (out, err) in zip(builds, outputs):
        assert b.returncode == 0, err[-3000:]
    energies = {out.strip().splitlines()[-1] for out, _ in outputs}
    assert len(energies) == 1  # the same library, the same run
    from openmm_granular.engine.law import plugin

    libraries = list((tmp_path / "cache").rglob(plugin.LIBRARY))
    assert len(libraries) == 1
    assert not [p for p in (tmp_path / "cache").rglob("build-*") if p.is_dir()]
    # and a third process loads it from the cache without building
    again = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, timeout=300)
    assert again.returncode == 0 and again.stdout.strip().splitlines()[-1] in energies


def _fake_compile(built):
    """A stand-in for nativebuild.compile_plugin: a whole build of a dummy library, recorded."""
    import json

    import openmm.version

    from openmm_granular.engine.law import nativebuild

    def compile_plugin(out, **kwargs):
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / nativebuild.LIBRARY).write_bytes(b"not a library " * 300)
        info = {"openmm": openmm.version.full_version, "sources": nativebuild.sources_digest(),
                "libraries": {nativebuild.LIBRARY: nativebuild.file_sha256(
                    out / nativebuild.LIBRARY)}}
        (out / nativebuild.BUILD_INFO).write_text(json.dumps(info))
        built.append(out)

    return compile_plugin


def test_a_damaged_cached_plugin_is_never_loaded_but_set_aside_and_built_again(tmp_path,
                                                                               monkeypatch):
    """A cached library truncated to 1 KB (an interrupted copy, a full disk) no longer has
    the sha256 its build recorded: the check refuses it before anything loads it, the
    build is set aside (kept, renamed) and made again, with a line saying so; a build for
    another OpenMM is refused by name."""
    import json

    from openmm_granular.engine.law import nativebuild

    monkeypatch.setenv("GRANULAR_PLUGIN_CACHE", str(tmp_path))
    monkeypatch.delenv("GRANULAR_NATIVE", raising=False)
    built = []
    monkeypatch.setattr(nativebuild, "compile_plugin", _fake_compile(built))
    folder = nativebuild.cache_folder()
    path, aside = nativebuild.cached_build()
    assert aside is None and built == [folder] and nativebuild.check(folder) is None
    assert nativebuild.cached_build() == (path, None) and len(built) == 1  # kept, not rebuilt
    path.write_bytes(path.read_bytes()[:1024])
    assert "is damaged" in nativebuild.check(folder)
    again, aside = nativebuild.cached_build()
    assert again == path and len(built) == 2 and nativebuild.check(folder) is None
    damaged, = tmp_path.glob(f"{folder.name}.damaged-*")
    assert "is damaged" in aside and damaged.name in aside
    assert (damaged / nativebuild.LIBRARY).stat().st_size == 1024
    info = json.loads((folder / nativebuild.BUILD_INFO).read_text())
    (folder / nativebuild.BUILD_INFO).write_text(json.dumps(dict(info, openmm="7.0")))
    assert "built against OpenMM 7.0" in nativebuild.check(folder)
    (folder / nativebuild.BUILD_INFO).write_text("{")
    assert "build-info.json is damaged" in nativebuild.check(folder)


def test_an_unwritable_plugin_cache_falls_back_to_the_custom_force_naming_the_folder(
        tmp_path):
    """The cache folder cannot be made (here: under a file): "auto" uses the
    CustomNonbondedForce with one warning naming the folder; a run still works."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    code = ("import warnings\n"
            "import openmm_granular as g\n"
            "from openmm_granular.engine.law import plugin\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    assert plugin.resolve(None, 'CPU') == 'custom'\n"
            "    g.run_impulse(g.hexagonal(8, 4), 0.01, steps=20, platform='Reference')\n"
            "said = [str(w.message) for w in caught if 'Hertz' in str(w.message)]\n"
            "print(len(said)); print(said[0])\n")
    env = dict(os.environ, GRANULAR_PLUGIN_CACHE=str(blocker / "cache"),
               GRANULAR_CONTACT_FORCE="auto")
    env.pop("GRANULAR_NATIVE", None)
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    count, message = done.stdout.strip().splitlines()[-2:]
    assert count == "1", done.stdout
    assert "CustomNonbondedForce" in message and "not writable" in message
    assert str(blocker) in message


@pytest.mark.parametrize("argv, message", [
    (["--up", "50"], "impact_speed=50 .* pass through one another; use impact_speed <= 3"),
    (["--nx", "1"], "nx=1 must be an integer >= 2"),
    (["--packing", "chain", "--n", "1"], "n=1 must be an integer >= 2"),
    (["--n-max", "500"], "n_max=500 .* beyond the Nyquist limit"),
    (["--dt", "1"], "dt=1 τ is beyond the stability limit"),
    (["--threads", "0"], "threads=0 must be an integer >= 1"),
    # it silently ran one step
    (["--time", "0.001"], r"duration=0.001 τ is shorter than one time step \(dt = 0.01415 τ\)"),
])
def test_impulses_that_cannot_work_are_refused_before_any_file(tmp_path, capsys, argv, message):
    import re

    out = tmp_path / "run.h5"
    assert cli.main(["impulse", *argv, "--no-progress", "--out", str(out)]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not out.exists()


@pytest.fixture
def read_only(tmp_path):
    """A read-only file system (a tmpfs mounted ro: permissions do not stop root)."""
    where = tmp_path / "ro"
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(where)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        if os.environ.get("CI"):
            pytest.fail(f"cannot mount a tmpfs in CI: {done.stderr.strip()}")
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    yield where
    subprocess.run(["umount", "-l", str(where)], capture_output=True)


def _one_line_error(capsys, message):
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err
    return err


def test_output_folders_that_cannot_be_written_are_refused_before_any_run(
        tmp_path, capsys, read_only, monkeypatch):
    """A read-only or file-as-folder --out gave a traceback; `run chain_1d` computed
    everything first, then lost it at mkdir."""
    from openmm_granular.paper import chain_1d

    monkeypatch.setattr(chain_1d, "interface_run", lambda *a: pytest.fail("it ran"))
    a_file = tmp_path / "a-file"
    a_file.write_text("not a folder\n")
    cases = [
        (["run", "chain_1d", "--quick", "--out", str(read_only / "out")],
         f"--out {read_only / 'out'}: cannot write in {read_only} (a read-only file system)"),
        (["run", "chain_1d", "--quick", "--out", str(a_file)],
         f"--out {a_file} is a file, not a folder"),
        (["run", "chain_1d", "--quick", "--out", str(a_file / "sub")],
         f"--out {a_file / 'sub'}: {a_file} is a file, not a folder"),
        (["reproduce", "--quick", "--only", "chain_1d", "--out", str(read_only / "r")],
         "(a read-only file system)"),
        (["impulse", "--no-progress", "--out", str(read_only / "run.h5")],
         f"the folder of --out {read_only}: cannot write in {read_only}"),
        (["impulse", "--no-progress", "--out", str(a_file / "run.h5")],
         f"the folder of --out {a_file} is a file, not a folder"),
    ]
    for argv, message in cases:
        assert cli.main(argv) == 2, argv
        _one_line_error(capsys, message)
    spec = tmp_path / "sweep.toml"
    spec.write_text(f'[sweep]\nout = "{read_only / "s"}"\n[base]\npacking = "hexagonal"\n'
                    f'nx = 20\nny = 4\nimpact_speed = 0.01\nduration = 10.0\n')
    assert cli.main(["sweep", str(spec)]) == 2
    _one_line_error(capsys, "sweep.out")


def test_an_os_error_of_any_command_is_one_line_with_exit_1(tmp_path, capsys, monkeypatch):
    """A full disk's clear message came with a traceback."""
    import errno

    from openmm_granular.paper import chain_1d

    def full(*args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "x.h5"))

    monkeypatch.setattr(chain_1d, "interface_run", full)
    assert cli.main(["run", "chain_1d", "--quick", "--out", str(tmp_path / "c")]) == 1
    err = _one_line_error(capsys, f"{tmp_path / 'x.h5'}: No space left on device; free some "
                                  f"space and run it again")
    assert len(err.strip().splitlines()) == 1
    # any command: the catch-all of main()
    monkeypatch.setattr(cli.runs, "_impulse", full)
    assert cli.main(["impulse"]) == 1
    assert len(_one_line_error(capsys, "No space left on device").strip().splitlines()) == 1
    from openmm_granular.cli import common

    assert common.os_message(OSError(errno.EROFS, os.strerror(errno.EROFS), "/x")) == (
        "/x: Read-only file system; choose a writable --out")


def test_resume_names_the_platform_it_must_continue_on(run_file, tmp_path, capsys):
    """`resume --platform CPU` was "unrecognized arguments"."""
    from openmm_granular.engine.runfile.reader import checkpoint_path

    killed = tmp_path / "killed.h5"
    shutil.copy(run_file, killed)
    with h5py.File(killed, "r+") as f:
        f.attrs["complete"] = False
    checkpoint_path(killed).write_bytes(b"a checkpoint")
    assert cli.main(["resume", str(killed), "--platform", "CPU"]) == 2
    _one_line_error(capsys, f"platform='CPU': {killed} ran on Reference, and a resume "
                            f"continues on it (an OpenMM checkpoint loads only on the "
                            f"platform that wrote it)")
