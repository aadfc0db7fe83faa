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
from openmm_granular.engine.integrity import RunFileDamaged, check, salvage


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
    from openmm_granular.engine import integrity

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
