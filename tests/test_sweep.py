"""Sweeps on Dask: complete, resumable, fault tolerant, the same in a worker as here."""

import csv
import os
import signal
import threading
import time

import numpy as np
import pytest

from openmm_granular.runfile import load_run
from openmm_granular.sweep import load_spec, run_task, sweep, tasks


def _spec(out, seeds=(0, 1), duration=60.0, nx=40):
    return dict(sweep=dict(out=str(out), seeds=list(seeds)),
                base=dict(packing="hexagonal", nx=nx, ny=4, impact_speed=0.01,
                          duration=duration, platform="Reference", interval=50),
                vary=dict(mass_disorder=[0.1, 0.2]))


def test_sweep_completes_matches_its_files_and_reruns_nothing(tmp_path):
    rows = sweep(_spec(tmp_path / "s"), workers=2, progress=False)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"ran"}
    with open(tmp_path / "s" / "index.csv") as f:
        index = list(csv.DictReader(f))
    assert [r["path"] for r in index] == [r["path"] for r in rows]
    for r in index:
        data = load_run(r["path"])
        assert data["attrs"]["complete"]
        assert float(r["energy_drift"]) == pytest.approx(
            np.max(np.abs(data["thermo"]["drift"])), rel=1e-12)
        assert float(r["mass_disorder"]) in (0.1, 0.2) and int(r["seed"]) in (0, 1)
    assert not list((tmp_path / "s").glob("*.partial*"))
    with open(tmp_path / "s" / "ensemble.csv") as f:
        ensemble = list(csv.DictReader(f))
    assert [int(e["seeds"]) for e in ensemble] == [2, 2]
    before = {r["path"]: os.stat(r["path"]).st_mtime_ns for r in rows}
    again = sweep(_spec(tmp_path / "s"), workers=2, progress=False)
    assert [r["status"] for r in again] == ["reused"] * 4
    assert {r["path"]: os.stat(r["path"]).st_mtime_ns for r in again} == before


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_still_gives_every_run_once(tmp_path):
    """SIGKILL one of two workers while runs go: Dask retries, each run ends once (~40 s)."""
    from distributed import Client, LocalCluster

    spec = _spec(tmp_path / "k", seeds=(0, 1), duration=150.0)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        result = {}
        thread = threading.Thread(target=lambda: result.update(rows=sweep(
            spec, scheduler=cluster.scheduler_address, progress=False)))
        thread.start()
        deadline = time.time() + 60
        while not list((tmp_path / "k").glob("*.partial.h5")) and time.time() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)  # a run under way in that worker
        os.kill(pids[0], signal.SIGKILL)
        thread.join(timeout=300)
    rows = result["rows"]
    paths = [r["path"] for r in rows]
    assert len(rows) == 4 and len(set(paths)) == 4
    assert sorted(paths) == sorted(str(p) for p in (tmp_path / "k").glob("*-seed*.h5")
                                   if ".partial" not in p.name)
    assert all(load_run(p)["attrs"]["complete"] for p in paths)


def test_a_run_in_a_worker_equals_the_same_run_here(tmp_path):
    spec = load_spec(_spec(tmp_path / "w", seeds=(3,), duration=30.0))
    rows = sweep(_spec(tmp_path / "w", seeds=(3,), duration=30.0), workers=1, progress=False)
    params, seed, path = tasks(spec)[0]
    here = run_task(params, seed, tmp_path / "here.h5")
    assert here["status"] == "ran"
    a, b = load_run(rows[0]["path"]), load_run(tmp_path / "here.h5")
    np.testing.assert_array_equal(a["bins"]["vx"], b["bins"]["vx"])
    np.testing.assert_array_equal(a["thermo"]["total"], b["thermo"]["total"])


def test_bad_specs_name_the_problem(tmp_path):
    base = _spec(tmp_path)
    with pytest.raises(ValueError, match="vary.spin: unknown parameter"):
        load_spec(dict(base, vary=dict(spin=[1.0])))
    with pytest.raises(ValueError, match="vary.mass_disorder .* non-empty"):
        load_spec(dict(base, vary=dict(mass_disorder=[])))
    with pytest.raises(ValueError, match="num = 0"):
        load_spec(dict(base, vary=dict(mass_disorder=dict(start=0.1, stop=0.2, num=0))))
    with pytest.raises(ValueError, match="both in \\[base\\] and \\[vary\\]"):
        load_spec(dict(base, vary=dict(nx=[10, 20])))
    with pytest.raises(ValueError, match="repeats"):
        load_spec(dict(base, vary=dict(mass_disorder=[0.1, 0.1])))
    bad = tmp_path / "dup.toml"
    bad.write_text('[sweep]\nseeds = [0]\n[base]\npacking = "hexagonal"\nnx = 10\nnx = 20\n')
    with pytest.raises(ValueError, match="dup.toml"):
        load_spec(bad)
    assert [round(v, 6) for v in load_spec(dict(base, vary=dict(mass_disorder=dict(
        start=0.01, stop=0.1, num=3, log=True))))["vary"]["mass_disorder"]] == [
        0.01, 0.031623, 0.1]
    start = time.time()
    with pytest.raises(ValueError, match="cannot be reached"):
        sweep(base, scheduler="tcp://127.0.0.1:1", progress=False)
    assert time.time() - start < 20
