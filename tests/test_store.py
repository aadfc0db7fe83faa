"""The store's faults: two makers of one product, damaged products, runs missing rows."""

import json
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.run.impulse_run import RunSpec
from openmm_granular.workflow.products import run_damage, run_file, run_key
from openmm_granular.workflow.store import Key, Store

#: One small run: 160 grains, 3000 steps on Reference (about 2 s), 301 bins rows.
STEPS, INTERVAL = 3000, 10

_MAKER = textwrap.dedent(f"""
    import logging
    import os
    import sys
    import time
    from pathlib import Path

    import openmm_granular as g
    from openmm_granular.engine.run.impulse_run import RunSpec
    from openmm_granular.workflow.products import run_file
    from openmm_granular.workflow.store import Store

    logging.basicConfig(level=logging.INFO)  # the store's messages, on stderr
    packing = g.hexagonal(40, 4)
    spec = RunSpec.build(packing, 0.01, steps={STEPS}, interval={INTERVAL},
                         platform="Reference")
    # a barrier: both processes ready (imports done, plugin loaded) before either asks
    gate = Path(sys.argv[3])
    (gate / str(os.getpid())).touch()
    while len(list(gate.iterdir())) < 2:
        time.sleep(0.01)
    run, status = run_file(Store(sys.argv[1]), packing, spec, label=sys.argv[2])
    print(status, len(run["bins"]["step"]), int(run["bins"]["step"][-1]))
""")


def _spec():
    packing = g.hexagonal(40, 4)
    return packing, RunSpec.build(packing, 0.01, steps=STEPS, interval=INTERVAL,
                                  platform="Reference")


def _quiet_store(root, lines=None):
    return Store(root, log=(lines.append if lines is not None else lambda line: None))


def _two_makers(root, label):
    """Two processes asking ``root``'s store for one run at the same moment; their output."""
    gate = Path(tempfile.mkdtemp(prefix="gate-", dir=root.parent))
    makers = [subprocess.Popen([sys.executable, "-c", _MAKER, str(root), label, str(gate)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
              for _ in range(2)]
    done = [m.communicate(timeout=300) for m in makers]
    assert [m.returncode for m in makers] == [0, 0], [err for _, err in done]
    return done


@pytest.mark.parametrize("attempt", range(3))
def test_two_processes_making_one_run_at_once_store_it_once_and_whole(tmp_path, attempt):
    """Two processes started together on one store: before the store's lock, one died
    (``already open for write/SWMR``, ``BlockingIOError``, a failed write) 5 times out of
    5, and a survivor could publish a run with rows missing.  Now one makes it, the other
    waits for it, says so, and reuses it."""
    root = tmp_path / "store"
    root.mkdir()
    done = _two_makers(root, "race")
    statuses = sorted(out.split()[0] for out, _ in done)
    assert statuses == ["ran", "reused"]
    assert {tuple(out.split()[1:]) for out, _ in done} == {(str(STEPS // INTERVAL + 1),
                                                           str(STEPS))}
    assert sum("another process is making it; waiting" in err for _, err in done) == 1
    published = sorted(p.name for p in (root / "run").iterdir() if p.suffix == ".h5")
    assert len(published) == 1 and not list((root / "run").glob("*.partial*"))
    assert run_damage(root / "run" / published[0]) is None


def _stored_run(root):
    packing, spec = _spec()
    store = _quiet_store(root)
    run, status = run_file(store, packing, spec, label="r")
    assert status == "ran"
    return store, packing, spec, store.path(run_key(packing, spec, "r"), ".h5"), run


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A store holding one complete run (copied by each test that damages it)."""
    root = tmp_path_factory.mktemp("store")
    _, _, _, path, run = _stored_run(root)
    return root, path.relative_to(root), run


def _copy(stored, tmp_path):
    root, relative, run = stored
    shutil.copytree(root, tmp_path / "s")
    packing, spec = _spec()
    return tmp_path / "s", tmp_path / "s" / relative, packing, spec, run


def test_a_run_missing_rows_is_never_published_but_run_again(stored, tmp_path):
    """A partial file marked complete whose bins lack their tail, or have a gap, was
    published as is (its summary then changed r and a verdict)."""
    root, path, packing, spec, run = _copy(stored, tmp_path)
    key = run_key(packing, spec, "r")
    store = _quiet_store(root)
    partial = store.partial(key, ".h5")
    shutil.copy(path, partial)
    with h5py.File(partial, "r+") as f:
        f["bins/rows"][()] = 250  # the tail missing
    tail = "stream 'bins' has 250 of its 301 rows (steps 0 to 3000 every 10)"
    assert run_damage(partial) == tail
    gap = tmp_path / "gap.h5"
    shutil.copy(path, gap)
    with h5py.File(gap, "r+") as f:
        f["bins/step"][100:] += 410  # a gap of 410 steps
    assert run_damage(gap) == ("stream 'bins' has step 1410 at row 100, where step 1000 "
                               "was due (a gap or a repeat)")
    path.unlink()
    lines = []
    again, status = run_file(_quiet_store(root, lines), packing, spec, label="r")
    assert status == "ran"
    assert any(f"marked complete but {tail}; rerun" in line for line in lines)
    np.testing.assert_array_equal(again["bins"]["step"], np.arange(0, STEPS + 1, INTERVAL))
    np.testing.assert_array_equal(again["bins"]["vx"], run["bins"]["vx"])


def _overwrite_inside_a_chunk(path, dataset, size=3072):
    with h5py.File(path, "r") as f:
        offset = f[dataset].id.get_chunk_info(0).byte_offset
    with open(path, "r+b") as f:
        f.seek(offset + 64)
        f.write(b"\x5a" * size)


def test_a_stored_run_with_changed_bytes_is_set_aside_and_run_again(stored, tmp_path):
    """3 KB overwritten inside a bins/vx chunk were read silently (r from 0.527 to 0.138)."""
    root, path, packing, spec, run = _copy(stored, tmp_path)
    _overwrite_inside_a_chunk(path, "bins/vx")
    lines = []
    again, status = run_file(_quiet_store(root, lines), packing, spec, label="r")
    assert status == "ran"
    assert any("is damaged (its bytes changed since it was published (SHA-256 differs)); "
               "set aside as" in line for line in lines)
    kept, = [p for p in (root / "damaged").glob(f"{path.name}.*")  # kept for inspection
             if not p.name.startswith(f"{path.name}.json")]
    np.testing.assert_array_equal(again["bins"]["vx"], run["bins"]["vx"])
    assert run_damage(path) is None and kept.stat().st_size == path.stat().st_size


def test_a_run_stored_without_a_digest_is_checked_by_its_hdf5_checksums(stored, tmp_path):
    """A store written before records held digests: the chunks' Fletcher-32 finds it."""
    root, path, packing, spec, run = _copy(stored, tmp_path)
    record = path.with_name(path.name + ".json")
    old = json.loads(record.read_text())
    record.write_text(json.dumps({k: v for k, v in old.items() if k not in ("sha256", "size")}))
    _overwrite_inside_a_chunk(path, "bins/vx")
    assert run_damage(path).startswith("stream 'bins' cannot be read whole (a damaged chunk")
    lines = []
    again, status = run_file(_quiet_store(root, lines), packing, spec, label="r")
    assert status == "ran" and any("set aside as" in line for line in lines)
    np.testing.assert_array_equal(again["bins"]["vx"], run["bins"]["vx"])


def test_a_truncated_stored_run_is_set_aside_and_run_again(stored, tmp_path):
    """It failed every rerun with "is damaged", until deleted by hand."""
    root, path, packing, spec, run = _copy(stored, tmp_path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    lines = []
    again, status = run_file(_quiet_store(root, lines), packing, spec, label="r")
    assert status == "ran" and any("its size is" in line and "set aside" in line
                                   for line in lines)
    np.testing.assert_array_equal(again["bins"]["vx"], run["bins"]["vx"])


def test_a_truncated_stored_packing_is_named_set_aside_and_made_again(tmp_path):
    from openmm_granular.engine.model.packing import PackingError

    store, lines = _quiet_store(tmp_path), []
    store.log = lines.append
    key = Key("packing", "hex", dict(nx=6, ny=4))
    made = []

    def make():
        made.append(1)
        return g.hexagonal(6, 4)

    fetch = dict(suffix=".h5", load=g.load_packing, save=g.save_packing)
    first, path, reused = store.fetch(key, make, **fetch)
    assert not reused and made == [1]
    path.write_bytes(path.read_bytes()[:600])
    # outside the store, the error names the file (it was a traceback from h5py)
    with pytest.raises(PackingError, match=f"{path} is not a readable packing file"):
        g.load_packing(path)
    # a record without a digest: the load's failure sets it aside too
    record = store.record_path(key, ".h5")
    record.write_text(json.dumps({k: v for k, v in json.loads(record.read_text()).items()
                                  if k != "sha256"}))
    again, _, reused = store.fetch(key, make, **fetch)
    assert not reused and made == [1, 1]
    assert any("is not a readable packing file" in line and "set aside" in line
               for line in lines)
    np.testing.assert_array_equal(again.positions, first.positions)
    _, _, reused = store.fetch(key, make, **fetch)
    assert reused and made == [1, 1]


def test_two_processes_finding_one_damaged_run_set_it_aside_once(stored, tmp_path):
    """The set-aside happens under the product's lock: one process moves it and runs it
    again, the other waits and reuses the new one."""
    root, path, packing, spec, run = _copy(stored, tmp_path)
    _overwrite_inside_a_chunk(path, "bins/vx")
    done = _two_makers(root, "r")
    assert sorted(out.split()[0] for out, _ in done) == ["ran", "reused"]
    assert sum("set aside as" in err for _, err in done) == 1
    assert len([p for p in (root / "damaged").iterdir() if p.suffix != ".json"
                and ".json." not in p.name]) == 1
    assert run_damage(path) is None


def test_a_key_changes_with_a_library_version_or_the_plugins_flags(monkeypatch):
    """A product made by other libraries is not reused after an upgrade: the versions of
    OpenMM, numpy, scipy, numba and h5py and the plugin's build flags are in every key (the
    key covered only the package's own code)."""
    from openmm_granular.workflow import store

    here = store.Key("run", "x", {"a": 1}, code="c")
    assert here.record["libraries"] == store.library_versions()
    assert set(here.record["libraries"]) == set(store.LIBRARIES) | {"plugin"}
    for name in store.LIBRARIES + ("plugin",):
        other = dict(store.library_versions(), **{name: "0.0-another"})
        moved = store.Key("run", "x", {"a": 1}, code="c", libraries=other)
        assert moved.digest != here.digest
        assert moved.differences(here.record) == ["libraries"]
    store.library_versions.cache_clear()
    monkeypatch.setenv("GRANULAR_NATIVE", "1")  # a plugin built for this CPU
    try:
        assert store.Key("run", "x", {"a": 1}, code="c").digest != here.digest
    finally:
        monkeypatch.delenv("GRANULAR_NATIVE")
        store.library_versions.cache_clear()
    assert store.Key("run", "x", {"a": 1}, code="c").digest == here.digest
