"""Sweeps on Dask: complete, resumable, fault tolerant, the same in a worker as here."""

import csv
import os
from pathlib import Path
import signal
import threading
import time

import numpy as np
import pytest

from openmm_granular.analysis.attenuation import analyse, profile_of_run
from openmm_granular.analysis.fits import fit_exponential, fit_power_law
from openmm_granular.engine.model.lattices import grain_spacing
from openmm_granular.engine.runfile.reader import load_run
from openmm_granular.workflow.scaling import scaling
from openmm_granular.workflow.sweep import load_spec, run_task, sweep, tasks
from openmm_granular.analysis.theory import PRESSURE_ENERGY_EXPONENT


def _spec(out, seeds=(0, 1), duration=60.0, nx=40):
    return dict(sweep=dict(out=str(out), seeds=list(seeds)),
                base=dict(packing="hexagonal", nx=nx, ny=4, impact_speed=0.01,
                          duration=duration, platform="Reference", interval=50),
                vary=dict(mass_disorder=[0.1, 0.2]))


def _number(text):
    return float(text) if text not in ("", None) else float("nan")


def _same(value, expected):
    """A CSV number equals a recomputed one (both NaN counts as equal)."""
    if not np.isfinite(expected):
        return not np.isfinite(_number(value))
    return _number(value) == pytest.approx(expected, rel=1e-9, abs=0)


def test_scaling_fits_each_seed_then_averages_over_seeds():
    energies = [0.5, 1.0, 2.0, 4.0]
    rows = [dict(seed=s, n=n, energy=e, c=3.0 * e ** a, c_error=0.03 * e ** a)
            for n, exponents in ((8, (0.1, 0.2)), (16, (0.3, 0.4)))
            for s, a in zip((0, 1), exponents) for e in energies]
    rows.append(dict(seed=2, n=8, energy=1.0, c=1.0, c_error=0.1))  # one energy: no fit
    rows.append(dict(seed=2, n=8, energy=2.0, c=float("nan"), c_error=0.1))
    out = scaling(rows, "energy", ["c"], by=["n"])
    assert [(e["n"], e["seeds"]) for e in out] == [(8, 2), (16, 2)]
    for e, (a, b) in zip(out, ((0.1, 0.2), (0.3, 0.4))):
        assert e["exponent"] == pytest.approx((a + b) / 2, rel=1e-12)
        assert e["seed_error"] == pytest.approx(abs(b - a) / 2, rel=1e-9)  # s/√2
        u = np.log(energies)  # exact laws: the error propagated from the 1 % point errors
        assert e["fit_error"] == pytest.approx(0.01 / np.sqrt(np.sum((u - u.mean()) ** 2)))
        assert e["exponent_error"] == max(e["seed_error"], e["fit_error"] / np.sqrt(2))
        assert e["per_seed"] == f"0:{a:.6g};1:{b:.6g}"
    assert scaling(rows, "energy", ["missing"]) == []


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
        # the regime-selected decay fits of the run, recomputed from its file
        prof = profile_of_run(data, spacing=grain_spacing(data["packing"]))
        use = prof.usable
        decay = analyse(prof.distance[use], prof.amplitude[use], prof.arrival[use])
        assert r["decay_model"] == decay.regimes.model
        for q, fit in (("exponential_rate", decay.exponential), ("power_exponent", decay.power),
                       ("shock_time_exponent", decay.shock_time)):
            assert _same(r[q], np.nan if fit is None else fit.value)
            assert _same(r[f"{q}_error"], np.nan if fit is None else fit.error)
        assert _same(r["amplitude_rate"], fit_exponential(prof.distance[use],
                                                          prof.amplitude[use]).value)
    assert any(np.isfinite(_number(r["exponential_rate"])) for r in index)
    assert not list((tmp_path / "s").rglob("*.partial*"))
    # every run file is in the sweep's store, named by its label and key
    assert all(Path(r["path"]).parent == tmp_path / "s" / "store" / "run"
               and Path(r["path"]).name.startswith(r["label"]) for r in rows)
    with open(tmp_path / "s" / "ensemble.csv") as f:
        ensemble = list(csv.DictReader(f))
    assert [int(e["seeds"]) for e in ensemble] == [2, 2]
    for e in ensemble:
        members = [r for r in index if r["mass_disorder"] == e["mass_disorder"]]
        for q in ("amplitude_rate", "exponential_rate"):
            values = np.array([_number(m[q]) for m in members])
            values = values[np.isfinite(values)]
            assert int(e[f"{q}_seeds"]) == values.size
            if values.size:
                assert float(e[q]) == pytest.approx(values.mean(), rel=1e-12)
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
        while not list((tmp_path / "k").rglob("*.partial.h5")) and time.time() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)  # a run under way in that worker
        os.kill(pids[0], signal.SIGKILL)
        thread.join(timeout=300)
    rows = result["rows"]
    paths = [r["path"] for r in rows]
    assert len(rows) == 4 and len(set(paths)) == 4
    assert sorted(paths) == sorted(str(p) for p in (tmp_path / "k").rglob("*-seed*.h5")
                                   if ".partial" not in p.name)
    assert all(load_run(p)["attrs"]["complete"] for p in paths)


@pytest.mark.filterwarnings("ignore:no grain is usable")  # 30 τ: the fits have no grain
def test_a_run_in_a_worker_equals_the_same_run_here(tmp_path):
    spec = load_spec(_spec(tmp_path / "w", seeds=(3,), duration=30.0))
    rows = sweep(_spec(tmp_path / "w", seeds=(3,), duration=30.0), workers=1, progress=False)
    params, seed, label = tasks(spec)[0]
    here = run_task(params, seed, label, tmp_path / "here")
    assert here["status"] == "ran"
    a, b = load_run(rows[0]["path"]), load_run(here["path"])
    np.testing.assert_array_equal(a["bins"]["vx"], b["bins"]["vx"])
    np.testing.assert_array_equal(a["thermo"]["total"], b["thermo"]["total"])


def _sweep_in_a_worker(out):
    """A sweep run from inside a Dask worker (as a protocol that sweeps, under reproduce)."""
    from openmm_granular.workflow.cluster import nested

    rows = sweep(_spec(out, seeds=(3,), duration=30.0), workers=2, progress=False)
    return nested(), [r["status"] for r in rows]


def test_a_sweep_inside_a_worker_runs_its_tasks_there_instead_of_failing(tmp_path):
    from distributed import Client, LocalCluster

    from openmm_granular.workflow.cluster import nested

    assert not nested()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        inside, statuses = client.submit(_sweep_in_a_worker, tmp_path / "n").result()
    assert inside and statuses == ["ran", "ran"]


def test_the_command_prints_the_exponents_it_writes(tmp_path, capsys):
    """``openmm-granular sweep`` over three disorders: scaling.csv, printed (~10 s)."""
    from openmm_granular import cli

    spec = tmp_path / "spec.toml"
    spec.write_text('[sweep]\nout = "out"\nseeds = [0]\n[base]\npacking = "hexagonal"\n'
                    'nx = 40\nny = 4\nimpact_speed = 0.01\nduration = 60.0\n'
                    'platform = "Reference"\ninterval = 50\n'
                    '[vary]\nmass_disorder = [0.2, 0.3, 0.4]\n')
    assert cli.main(["sweep", str(spec), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    with open(tmp_path / "out" / "index.csv") as f:
        index = list(csv.DictReader(f))
    with open(tmp_path / "out" / "scaling.csv") as f:
        exponents = {e["quantity"]: e for e in csv.DictReader(f)}
    fit = fit_power_law([_number(r["mass_disorder"]) for r in index],
                        [_number(r["amplitude_rate"]) for r in index], growth=True,
                        y_error=[_number(r["amplitude_rate_error"]) for r in index])
    e = exponents["amplitude_rate"]
    assert float(e["exponent"]) == pytest.approx(fit.value, rel=1e-9) and e["seeds"] == "1"
    assert e["per_seed"] == f"0:{fit.value:.6g}" and not np.isfinite(_number(e["seed_error"]))
    assert float(e["exponent_error"]) == pytest.approx(fit.error, rel=1e-9)  # one seed: the fit's
    assert (f"amplitude_rate ∝ mass_disorder^a: a = {fit.value:.4g} ± {fit.error:.2g} (1 seed;"
            in printed)
    assert (tmp_path / "out" / "scaling.png").stat().st_size > 10_000  # a panel per exponent
    # two values scale nothing: the file of the earlier spec goes, the runs are reused
    spec.write_text(spec.read_text().replace("[0.2, 0.3, 0.4]", "[0.2, 0.3]"))
    assert cli.main(["sweep", str(spec), "--workers", "1"]) == 0
    assert "(2 reused)" in capsys.readouterr().out
    assert not (tmp_path / "out" / "scaling.csv").exists()
    assert not (tmp_path / "out" / "scaling.png").exists()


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
    with pytest.raises(ValueError, match="cannot be reached"):  # the client's own 5 s limit
        sweep(base, scheduler="tcp://127.0.0.1:1", progress=False)


# --- fluid tasks: the fluctuating state of Fig. 3, c_L against E_SW over packings ---

FLUID_K_MAX = 1.3  # 1/σ: k = 2πn/L_x, n = 1, 2, 3 in the N = 64, aspect 4 box (L_x ≈ 15.7 σ)


def _fluid_spec(out, seeds=(0, 1), duration=400.0, energies=(0.2, 0.5, 1.0)):
    return dict(sweep=dict(out=str(out), seeds=list(seeds)),
                base=dict(task="fluid", n=64, pressure=1e-6, aspect=4.0, force_tolerance=1e-2,
                          duration=duration, n_max=3, k_max=FLUID_K_MAX, platform="CPU",
                          threads=1),
                vary=dict(energy_factor=list(energies)))


@pytest.mark.filterwarnings("ignore:largest overlap")
def test_fluid_sweep_rows_match_their_files_and_the_ensemble_averages_them(tmp_path):
    """N = 64 jammed packings, 2 seeds × 3 energies on 2 workers, then a rerun (~25 s)."""
    from openmm_granular.engine.model.impulse import injected_energy
    from openmm_granular.analysis.fluid import analyse as fluid_analyse
    from openmm_granular.engine.model.impulse import Bins
    from openmm_granular.engine.law.integrators import default_timestep
    from openmm_granular.engine.model.jamming import jammed

    out = tmp_path / "f"
    rows = sweep(_fluid_spec(out), workers=2, progress=False)
    assert [r["status"] for r in rows] == ["ran"] * 6
    with open(out / "index.csv") as f:
        index = list(csv.DictReader(f))
    assert [r["path"] for r in index] == [r["path"] for r in rows]
    e_pc = {s: jammed(64, 0.1, aspect=4.0, seed=s).params["energy_per_grain"] * 64
            for s in (0, 1)}
    measured = 0
    for r in index:
        data = load_run(r["path"])
        p, packing = data["parameters"], data["packing"]
        assert data["attrs"]["complete"] and p["remove_drift"] and packing.periodic[0]
        assert float(r["pressure"]) == 1e-6 and r["task"] == "fluid"  # the packing's P
        # the Fig. 3 run: dt = t_c/100 at U_p, currents n = 1..3 every 20 steps
        assert p["dt"] == pytest.approx(default_timestep(p["impact_speed"], packing.masses)
                                        * 3.0, rel=1e-12)
        assert (p["n_max"], p["current_interval"], p["interval"]) == (3, 20, 200)
        assert p["steps"] * p["dt"] == pytest.approx(400.0, abs=p["dt"])
        # E_SW = f E_PC, E_PC from the packing of the same seed jammed at P = 0.1
        seed, factor = int(r["seed"]), float(r["energy_factor"])
        assert _same(r["E_PC"], e_pc[seed])
        energy = injected_energy(packing, p["impact_speed"], Bins.covering(packing, 1.0))
        assert _same(r["injected_energy"], energy)
        assert energy == pytest.approx(factor * e_pc[seed], rel=1e-9)
        assert _same(r["impact_speed"], p["impact_speed"])
        # the fluid numbers, recomputed from the file
        result = fluid_analyse(data, k_max=FLUID_K_MAX)
        long = result["longitudinal"]
        c = (np.nan, np.nan) if long["sound_speed"] is None else long["sound_speed"]
        measured += np.isfinite(c[0])
        assert _same(r["sound_speed"], c[0]) and _same(r["sound_speed_error"], c[1])
        assert np.isfinite(c[0]) or r["note"].startswith("no c_L")
        z = long["half_width"]
        assert _same(r["half_width_exponent"], np.nan if z is None else z[0].value)
        assert _same(r["state_pressure"], result["pressure"][0])
        assert _same(r["state_pressure_error"], result["pressure"][1])
        assert _same(r["contact_pressure"], result["contact_pressure"][0])
        assert _same(r["temperature"], result["temperature"][0])
        assert _same(r["t_start"], result["t_start"])
        assert 0 < float(r["t_start"]) < 400.0
        assert _same(r["largest_overlap"], np.max(data["thermo"]["max_overlap"]))
    assert measured >= 3  # c_L in (nearly) every state: the comparisons above test numbers
    with open(out / "ensemble.csv") as f:
        ensemble = list(csv.DictReader(f))
    assert [float(e["energy_factor"]) for e in ensemble] == [0.2, 0.5, 1.0]
    for e in ensemble:
        members = [r for r in index if r["energy_factor"] == e["energy_factor"]]
        assert int(e["seeds"]) == 2 == len(members)
        for q in ("sound_speed", "injected_energy", "state_pressure", "temperature"):
            values = np.array([_number(m[q]) for m in members])
            values = values[np.isfinite(values)]
            assert int(e[f"{q}_seeds"]) == values.size >= 1
            assert float(e[q]) == pytest.approx(values.mean(), rel=1e-12)
            assert _same(e[f"{q}_error"], values.std(ddof=1) / np.sqrt(values.size)
                         if values.size > 1 else np.nan)
    # scaling.csv: per seed, the weighted fit of each quantity against E_SW over the three
    # energies, then the mean over seeds
    with open(out / "scaling.csv") as f:
        exponents = {e["quantity"]: e for e in csv.DictReader(f)}
    assert sorted(exponents) == ["contact_pressure", "sound_speed", "state_pressure",
                                 "temperature"]
    for q, e in exponents.items():
        per_seed = []
        for seed in ("0", "1"):
            members = [r for r in index if r["seed"] == seed]
            per_seed.append(fit_power_law(
                [_number(m["injected_energy"]) for m in members],
                [_number(m[q]) for m in members], growth=True,
                y_error=[_number(m[f"{q}_error"]) for m in members]).value)
        assert e["x"] == "injected_energy" and int(e["seeds"]) == 2
        assert float(e["exponent"]) == pytest.approx(np.mean(per_seed), rel=1e-9)
        assert float(e["seed_error"]) == pytest.approx(np.std(per_seed, ddof=1) / np.sqrt(2),
                                                       rel=1e-6)
        assert float(e["exponent_error"]) == max(float(e["seed_error"]),
                                                 float(e["fit_error"]) / np.sqrt(2))
    # the physics: the contacts' pressure ∝ E^{3/5} (force ∝ δ^{3/2}, energy ∝ δ^{5/2}; an
    # ideal gas would give 1), T ∝ E
    assert float(exponents["contact_pressure"]["exponent"]) == pytest.approx(
        PRESSURE_ENERGY_EXPONENT, abs=0.05)
    assert float(exponents["temperature"]["exponent"]) == pytest.approx(1.0, abs=0.1)
    assert not list(out.rglob("*.partial*"))
    # a rerun recomputes nothing: every run reused, no file (run or packing) rewritten
    files = sorted(out.glob("store/run/*.h5")) + sorted(out.glob("store/packing/*.h5"))
    assert len(files) == 6 + 4  # 2 seeds × (fragile, compressed) packings
    before = {f: os.stat(f).st_mtime_ns for f in files}
    again = sweep(_fluid_spec(out), workers=2, progress=False)
    assert [r["status"] for r in again] == ["reused"] * 6
    assert {f: os.stat(f).st_mtime_ns for f in files} == before
    assert [r["sound_speed"] for r in again] == [r["sound_speed"] for r in rows]


class _Stop(Exception):
    pass


@pytest.mark.filterwarnings("ignore:largest overlap")
def test_an_interrupted_fluid_task_resumes_and_a_stale_partial_is_not_kept(tmp_path,
                                                                            monkeypatch):
    from openmm_granular.engine.reports import reporters
    from openmm_granular.engine.run import impulse_run as run_module
    from openmm_granular.engine.run.impulse_run import checkpoint_path

    store = tmp_path / "r" / "store"

    def interrupted(params, label):
        """Run a task until its second checkpoint, then stop it as a crash would."""
        original = reporters.CheckpointReporter.report
        calls = []

        def report(self, simulation, state):
            original(self, simulation, state)
            calls.append(simulation.currentStep)
            if len(calls) == 2:
                raise _Stop

        with monkeypatch.context() as m:
            m.setattr(reporters.CheckpointReporter, "report", report)
            with pytest.raises(_Stop):
                run_task(params, 0, label, store)
        partial, = [p for p in store.glob("run/*.partial.h5") if p not in before]
        assert checkpoint_path(partial).exists()
        assert not list(store.glob("run/*-seed0-*[0-9a-f].h5"))  # nothing published
        assert not load_run(partial)["attrs"].get("complete")
        before.add(partial)
        return partial

    spec = load_spec(_fluid_spec(tmp_path / "r", seeds=(0,), duration=120.0, energies=[1.0]))
    (params, seed, label), = tasks(spec)
    before = set()
    partial = interrupted(params, label)
    with monkeypatch.context() as m:  # a resume continues the file: no fresh run
        m.setattr(run_module, "run_impulse", lambda *a, **k: pytest.fail("ran afresh"))
        row = run_task(params, seed, label, store)
    assert row["status"] == "resumed"
    data = load_run(row["path"])
    assert data["attrs"]["complete"]
    steps, interval = data["parameters"]["steps"], data["parameters"]["interval"]
    np.testing.assert_array_equal(data["bins"]["step"], np.arange(0, steps + 1, interval))
    assert not partial.exists() and not checkpoint_path(partial).exists()

    # an interrupted partial file of other parameters (here a shorter run) has another key,
    # so it is never passed off as this task's run: the task runs afresh
    Path(row["path"]).unlink()
    stale = interrupted(dict(params, duration=80.0), label)
    row = run_task(params, seed, label, store)
    assert row["status"] == "ran"
    assert load_run(row["path"])["parameters"]["steps"] == steps
    assert stale.exists()  # left as it was, for a resume of its own spec


def test_bad_fluid_specs_name_the_key(tmp_path):
    fluid = _fluid_spec(tmp_path / "x")
    impulse = _spec(tmp_path / "x")

    def with_base(spec, **changes):
        base = {k: v for k, v in dict(spec["base"], **changes).items() if v is not None}
        return dict(spec, base=base)

    with pytest.raises(ValueError, match=r"base.task = 'gas' must be one of \['fluid', "
                                         r"'impulse'\]"):
        load_spec(with_base(fluid, task="gas"))
    with pytest.raises(ValueError, match="vary.task: the task cannot be varied"):
        load_spec(dict(impulse, vary=dict(task=["impulse", "fluid"])))
    with pytest.raises(ValueError, match="base.energy_factor: a parameter of fluid tasks, "
                                         "not of this impulse task"):
        load_spec(with_base(impulse, energy_factor=1.0))
    with pytest.raises(ValueError, match="vary.n_max: a parameter of fluid tasks"):
        load_spec(dict(impulse, vary=dict(n_max=[4, 6])))
    with pytest.raises(ValueError, match="vary.energy_factor = -0.5 must be > 0 "
                                         r"\(E_SW / E_PC\)"):
        load_spec(dict(fluid, vary=dict(energy_factor=[0.3, -0.5])))
    with pytest.raises(ValueError, match="base.energy_factor = 'high' must be float"):
        load_spec(dict(with_base(fluid, energy_factor="high"), vary={}))
    with pytest.raises(ValueError, match="base.impact_speed = 0.0 must be > 0"):
        load_spec(dict(with_base(fluid, impact_speed=0.0), vary={}))
    with pytest.raises(ValueError, match="exactly one of impact_speed .* or energy_factor"):
        load_spec(with_base(fluid, impact_speed=0.3))
    with pytest.raises(ValueError, match="exactly one of impact_speed .* got neither"):
        load_spec(dict(fluid, vary={}))
    with pytest.raises(ValueError, match="base.timestep_divisor = 5.0 must be >= 10"):
        load_spec(with_base(fluid, timestep_divisor=5))
    with pytest.raises(ValueError, match="base.packing = 'hexagonal': a fluid task runs in "
                                         "a periodic jammed packing"):
        load_spec(with_base(fluid, packing="hexagonal"))
    with pytest.raises(ValueError, match="base.nx: unknown parameter of a jammed fluid"):
        load_spec(with_base(fluid, nx=10))
    with pytest.raises(ValueError, match=r"missing parameter\(s\) \['n'\]"):
        load_spec(with_base(fluid, n=None))
    with pytest.raises(ValueError, match="base.segment = 2 must be >= 4"):
        load_spec(with_base(fluid, segment=2))
    # the default n_max = 24 needs L_x >= 48 σ: N = 64 at aspect 4 has L_x ≈ 15.7 σ
    with pytest.raises(ValueError, match=r"n_max = 24 is beyond the bins' Nyquist limit .* "
                                         r"n = 64 grains at aspect = 4 .* n_max <= 8"):
        load_spec(with_base(fluid, n_max=None))
    with pytest.raises(ValueError, match="n_max = 9 is beyond"):
        load_spec(dict(with_base(fluid, n_max=None), vary=dict(fluid["vary"], n_max=[3, 9])))
    load_spec(with_base(fluid, n_max=7))  # the true limit, floor(15.7 / 2), is accepted
    with pytest.raises(ValueError, match="sweep.seeds"):  # refused before anything exists
        sweep(dict(fluid, sweep=dict(out=str(tmp_path / "y"), seeds=[])), progress=False)
    assert not (tmp_path / "y").exists()
    good = load_spec(fluid)
    assert good["base"]["packing"] == "jammed" and good["base"]["task"] == "fluid"
    assert (good["base"]["timestep_divisor"], good["base"]["compressed_pressure"]) == (100.0,
                                                                                       0.1)
    assert load_spec(impulse)["base"]["task"] == "impulse"


def test_a_packing_that_cannot_be_made_is_a_failed_row_not_a_failed_sweep(tmp_path, monkeypatch):
    """A JammingError is deterministic (a retry fails again): the task returns a row with
    status "failed", the reason and NaN numbers, and the ensemble averages the rest."""
    from openmm_granular.workflow import sweep as sw
    from openmm_granular.engine.model.jamming import JammingError

    def refuse(*args, **kwargs):
        raise JammingError("FIRE did not reach max|F| < 1e-08 in 10 steps", {})

    from openmm_granular.workflow import tasks as tk

    monkeypatch.setattr(tk, "jammed_packing", refuse)
    params = dict(task="impulse", packing="jammed", n=64, pressure=1e-3, impact_speed=0.01,
                  duration=5.0)
    row = sw.run_task(params, 3, "run-3", tmp_path / "store")
    assert row["status"] == "failed" and "JammingError" in row["note"]
    assert row["seed"] == 3 and row["path"] == "" and row["label"] == "run-3"
    assert not list(tmp_path.rglob("*.h5"))
    assert all(np.isnan(row[q]) for q in sw.QUANTITIES["impulse"])
    good = dict(row, status="ran", seed=4, amplitude_rate=0.02)
    better = dict(row, status="ran", seed=5, amplitude_rate=0.04)
    (entry,) = sw._ensemble([row, good, better], ["n"], sw.QUANTITIES["impulse"])
    assert entry["seeds"] == 3 and entry["amplitude_rate_seeds"] == 2
    assert entry["amplitude_rate"] == pytest.approx(0.03)


def _big_spec(out):
    spec = _spec(out, seeds=(0,))
    for key in ("impact_speed", "duration"):
        spec["base"].pop(key)
    spec["vary"] = dict(mass_disorder=dict(start=0.0, stop=0.2, num=100),
                        impact_speed=dict(start=0.001, stop=0.01, num=100),
                        duration=dict(start=50.0, stop=150.0, num=100))
    return spec


def test_a_sweep_of_a_million_runs_is_counted_and_refused_before_anything_starts(
        tmp_path, capsys, caplog, monkeypatch):
    """Three ranges of 100 values were accepted silently: the client grew to 1.7 GB and
    ran 188 of what would be a week's runs."""
    from openmm_granular import cli
    from openmm_granular.workflow import cluster
    from openmm_granular.workflow.sweep import MAX_RUNS, size

    spec = _big_spec(tmp_path / "big")
    # 160 grains × (the 100 durations sum to 10⁴ τ) × 10⁴ other combinations
    assert size(load_spec(spec)) == (10 ** 6, pytest.approx(1.6e10, rel=1e-12))
    monkeypatch.setattr(cluster, "client", lambda *a, **k: pytest.fail("a cluster started"))
    caplog.set_level("INFO", logger="openmm_granular")  # the count: a record of the package
    with pytest.raises(ValueError, match=r"the sweep has 1,000,000 runs, more than "
                                         r"max_runs = 10,000: .* max_runs = 1000000"):
        sweep(spec, progress=False)
    assert ("sweep: 1,000,000 runs (1,000,000 combinations × 1 seeds), 1.6e+10 grain·τ"
            in caplog.text)
    assert not (tmp_path / "big").exists()
    assert load_spec(spec)["max_runs"] == MAX_RUNS
    with pytest.raises(ValueError, match="sweep.max_runs = 0 must be an integer >= 1"):
        load_spec(dict(spec, sweep=dict(spec["sweep"], max_runs=0)))
    allowed = load_spec(dict(spec, sweep=dict(spec["sweep"], max_runs=10 ** 6)))
    assert allowed["max_runs"] == 10 ** 6
    # the command line: one line, exit 2, before any cluster; --max-runs sets the limit
    path = tmp_path / "small.toml"
    path.write_text(f"""[sweep]\nout = "{tmp_path / 'small'}"\nseeds = [0]\n[base]
packing = "hexagonal"\nnx = 40\nny = 4\nimpact_speed = 0.01\nduration = 60.0
[vary]\nmass_disorder = {{start = 0.0, stop = 0.2, num = 101}}\n""")
    assert cli.main(["sweep", str(path), "--max-runs", "100"]) == 2
    err = capsys.readouterr().err
    assert "sweep: 101 runs (101 combinations × 1 seeds), 9.7e+05 grain·τ" in err
    assert "error: the sweep has 101 runs, more than max_runs = 100" in err


def test_the_client_holds_one_wave_of_tasks_not_the_whole_sweep(tmp_path, monkeypatch):
    """Tasks are submitted as others complete (all 8 were submitted at once)."""
    from distributed import Client

    from openmm_granular.workflow import sweep as sw

    monkeypatch.setattr(sw, "WAVE_PER_WORKER", 2)
    held = []
    real_submit = Client.submit

    def submit(self, *args, **kwargs):
        future = real_submit(self, *args, **kwargs)
        held.append(len(self.futures))
        return future

    monkeypatch.setattr(Client, "submit", submit)
    rows = sweep(_spec(tmp_path / "w", seeds=(0, 1, 2, 3), duration=10.0, nx=20), workers=1,
                 progress=False)
    assert len(rows) == len(held) == 8 and all(r["status"] == "ran" for r in rows)
    assert max(held) <= 3  # a wave (1 worker × 2), and the one being released


# --- the Dask client: one given, or the configured scheduler, instead of a local cluster ---

def _no_local_cluster(monkeypatch):
    """From here on, starting a ``LocalCluster`` fails the test."""
    import distributed

    def refuse(*args, **kwargs):
        raise AssertionError("the sweep started a LocalCluster of its own")

    monkeypatch.setattr(distributed, "LocalCluster", refuse)


def test_a_sweep_runs_on_the_client_it_is_given_and_leaves_it_open(tmp_path, monkeypatch):
    from distributed import Client, LocalCluster, get_task_stream

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        _no_local_cluster(monkeypatch)
        with get_task_stream(client) as stream:
            rows = sweep(_spec(tmp_path / "c", seeds=(0,)), client=client, progress=False)
        assert [r["status"] for r in rows] == ["ran", "ran"]
        assert client.status == "running"  # still open: the caller's to close
        ran = sorted(t["key"] for t in stream.data if t["key"].startswith("granular-run-"))
        assert len(ran) == 2 and all(r["label"] in "".join(ran) for r in rows)
        assert client.submit(sum, [1, 2]).result() == 3  # and still usable
        with pytest.raises(ValueError, match="client=.* and scheduler=.*: give one"):
            sweep(_spec(tmp_path / "c", seeds=(0,)), client=client,
                  scheduler=cluster.scheduler_address, progress=False)


def test_a_sweep_uses_the_scheduler_address_dask_is_configured_with(tmp_path, monkeypatch):
    import dask
    from distributed import Client, LocalCluster, get_task_stream

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as watcher:
        _no_local_cluster(monkeypatch)
        with dask.config.set({"scheduler-address": cluster.scheduler_address}):
            with get_task_stream(watcher) as stream:
                rows = sweep(_spec(tmp_path / "a", seeds=(0,)), workers=2, progress=False)
        assert [r["status"] for r in rows] == ["ran", "ran"]
        ran = [t["key"] for t in stream.data if t["key"].startswith("granular-run-")]
        assert len(ran) == 2  # on the configured scheduler's worker, not a cluster of 2
    with dask.config.set({"scheduler-address": "tcp://127.0.0.1:1"}):  # named in the error
        with pytest.raises(ValueError, match="dask.config scheduler-address='tcp://127"):
            sweep(_spec(tmp_path / "a", seeds=(0,)), progress=False)
