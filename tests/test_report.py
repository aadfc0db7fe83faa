"""The reproduction: claims recomputed from summaries, the report, reproduce and resume."""

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from openmm_granular import cli

from openmm_granular.paper.claims import claims_of
from openmm_granular.paper.report import write_report

ROOT = Path(__file__).resolve().parents[1]


def _fluid_summary(g_fluid, g_error, sound=(0.1, 0.005)):
    """A Fig. 3 summary as the protocols write it, with chosen numbers."""
    return dict(
        protocol="fluid_state", quick=True, parameters=dict(n=256), E_PC=1.7,
        fragile=[dict(impact_speed=0.6, dt=0.019, energy_drift=1e-4)],
        compressed=dict(impact_speed=0.6, dt=0.019, energy_drift=1e-4),
        claims=dict(pressure_exponent="P ∝ E^a", sound_exponent="c ∝ E^{1/10}",
                    transverse="no transverse modes", half_width="k^1.5",
                    shear_modulus="zero shear modulus"),
        measured=dict(
            sound_exponent=dict(value=sound[0], error=sound[1]),
            transverse=dict(propagating_peaks=0, of=8),
            half_width=dict(value=1.5, error=0.05, favoured="KPZ 3/2"),
            shear_modulus=dict(fluid=[g_fluid, g_error], compressed_at_rest=[0.14, 0.02],
                               compressed_heated=[0.03, 0.03])))


def _verdicts(summary):
    return {c.key: c.verdict for c in claims_of(summary)}


def test_claims_are_judged_from_the_summary_numbers_both_ways():
    v = _verdicts(_fluid_summary(0.001, 0.007))
    assert v["shear_modulus"] == "agrees" and v["sound_exponent"] == "agrees"
    assert v["transverse"] == "agrees" and v["half_width"] == "agrees"
    v = _verdicts(_fluid_summary(0.05, 0.007, sound=(0.13, 0.005)))
    assert v["shear_modulus"] == "disagrees" and v["sound_exponent"] == "disagrees"
    # an error too large to tell 0 from the solid's 0.14 decides nothing
    assert _verdicts(_fluid_summary(0.0, 0.05))["shear_modulus"] == "inconclusive"
    # a stored verdict string is not trusted: the numbers are judged again
    summary = _fluid_summary(0.05, 0.007)
    summary["measured"]["shear_modulus"]["verdict"] = "agrees"
    assert _verdicts(summary)["shear_modulus"] == "disagrees"
    # the pressure exponent has the 3/5 scaling beside it, never as a verdict: the paper
    # gives no number for the fluctuating state
    for value in (0.6, 0.9):
        summary["measured"]["contact_pressure_exponent"] = dict(value=value, error=0.01)
        claim = next(c for c in claims_of(summary) if c.key == "contact_pressure_exponent")
        assert claim.theory == pytest.approx(3 / 5) and claim.paper is None
        assert claim.verdict == "reported" and "not tested" in claim.note


def _fig2_case(power):
    fit = None if power is None else dict(value=power[0], error=power[1])
    return dict(label="layers-eps0.3", model="both" if power else "exponential",
                fits=dict(power=fit, shock_time=dict(value=1.11, error=0.01)),
                energy=dict(rate=dict(value=0.01, error=0.001), model_rate=0.02),
                paper=dict(power_exponent=0.5, shock_time_exponent=1.1),
                theory=dict(power_exponent=0.5, shock_time_exponent=1.1), parameters={})


def test_fig2_claims_from_a_case():
    summary = dict(protocol="fig2b", cases=[_fig2_case((0.52, 0.03))])
    v = _verdicts(summary)
    assert v["power_exponent"] == "agrees" and v["decay_law"] == "agrees"
    assert v["shock_time_exponent"] == "agrees" and v["energy_rate"] == "disagrees"
    v = _verdicts(dict(protocol="fig2b", cases=[_fig2_case((0.3, 0.03))]))
    assert v["power_exponent"] == "disagrees"
    v = _verdicts(dict(protocol="fig2b", cases=[_fig2_case(None)]))
    assert v["power_exponent"].startswith("inconclusive") and v["decay_law"] == "disagrees"
    # a case of another size than the paper's (protocols/larger/) says so in its label
    longer = _fig2_case((0.5, 0.03))
    longer["parameters"] = dict(n=16000)
    cases = {c.case for c in claims_of(dict(protocol="fig2b", cases=[_fig2_case((0.5, 0.03)),
                                                                      longer]))}
    assert cases == {"layers-eps0.3", "layers-eps0.3, N = 16000"}


def test_sound_damping_claims_say_which_reference_the_smallest_k_favours():
    from openmm_granular.paper.sound_damping import compare

    measured = dict(time=dict(compare(1.55, 0.05, 0.05), records=8, resolution=1e-4))
    claims = claims_of(dict(protocol="sound_damping", measured=measured))
    assert len(claims) == 1 and claims[0].verdict == "agrees"  # 1.55 ± 0.05 against 1.5
    assert "favoured: KPZ 3/2" in claims[0].note and claims[0].theory == pytest.approx(5 / 3)
    none = claims_of(dict(protocol="sound_damping", measured={}))
    assert none[0].verdict.startswith("inconclusive")


def test_report_table_lists_every_claim(tmp_path):
    (tmp_path / "fig3").mkdir()
    summary = _fluid_summary(0.05, 0.007)
    summary["measured"]["contact_pressure_exponent"] = dict(value=0.61, error=0.01)
    (tmp_path / "fig3" / "fluid_state.json").write_text(json.dumps(summary))
    with pytest.raises(FileNotFoundError, match="is not a folder"):
        write_report(tmp_path / "fig3" / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no protocol summaries"):
        write_report(tmp_path / "empty")
    result = write_report(tmp_path)
    text = result["markdown"].read_text()
    assert text.count("| Fig. 3 |") == len(result["claims"]) == 5
    assert "zero shear modulus" in text and "| disagrees |" in text
    # a scaling drawn beside a number the paper does not give: shown, not judged
    assert "| 0.6 | 0.61 ± 0.01 | not tested | reported |" in text
    assert "<table>" in result["html"].read_text()


def _readme_command():
    """The README's main command (the first `openmm-granular reproduce` line)."""
    for line in (ROOT / "README.md").read_text().splitlines():
        if line.startswith("openmm-granular reproduce"):  # a line of a bash block
            return shlex.split(line.split("#")[0])
    raise AssertionError("README.md has no 'openmm-granular reproduce' line")


def _wait_for(path, process, timeout):
    start = time.time()
    while not path.exists():
        assert process.poll() is None, "reproduce ended before writing " + str(path)
        assert time.time() - start < timeout, f"{path} not written in {timeout} s"
        time.sleep(0.5)


def _screenshot(html, png):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("GRANULAR_REQUIRE_CHROMIUM"):
            pytest.fail("chromium is required here (GRANULAR_REQUIRE_CHROMIUM) but missing")
        pytest.skip("chromium is not installed")
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                    "--hide-scrollbars", f"--screenshot={png}", "--window-size=1200,2400",
                    html.resolve().as_uri()], check=True, capture_output=True, timeout=120)
    return png


def test_reproduce_quick_resumes_after_a_kill_and_renders_its_report(tmp_path):
    command = _readme_command()
    assert command[:2] == ["openmm-granular", "reproduce"]
    args = cli._parser().parse_args(command[1:])
    assert args.quick and args.only is None  # the README runs everything, quick
    out = tmp_path / "repro"
    argv = command[1:] + ["--only", "snapshots,fig2a", "--out", str(out)]
    run = subprocess.Popen([sys.executable, "-m", "openmm_granular.cli", *argv],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    done = out / "snapshots" / "snapshots-quick.json"
    try:
        _wait_for(done, run, timeout=300)
        time.sleep(3)  # fig2a under way
        run.send_signal(signal.SIGKILL)
    finally:
        run.wait(timeout=60)
    assert not (out / "fig2a" / "fig2a-quick.json").exists()
    before = done.stat().st_mtime_ns
    assert cli.main(argv) == 0
    assert done.stat().st_mtime_ns == before  # the finished protocol was skipped
    summary = json.loads((out / "fig2a" / "fig2a-quick.json").read_text())
    assert summary["protocol"] == "fig2a" and summary["quick"]
    text = (out / "report.md").read_text()
    assert "| Fig. 2a |" in text and "snapshots-quick_hexagonal" in text
    assert text.count("![") >= 4  # the snapshots and the fig2a figures
    html = out / "report.html"
    assert html.read_text().count("data:image/png;base64,") >= 4
    shot = _screenshot(html, tmp_path / "report.png")
    from matplotlib.image import imread

    pixels = imread(shot)[..., :3]
    # the figures rendered: the inferno disks of the snapshots colour a good part of the page
    coloured = np.ptp(pixels, axis=2) > 0.3
    assert coloured.mean() > 0.02
    # the report is rebuilt from the files alone
    (out / "report.md").unlink()
    assert cli.main(["report", str(out)]) == 0 and (out / "report.md").exists()


def test_reproduce_refuses_bad_input(tmp_path, capsys):
    assert cli.main(["reproduce", "--only", "fig9", "--out", str(tmp_path)]) == 2
    assert "fig9" in capsys.readouterr().err
    assert cli.main(["reproduce", "--platform", "Nowhere", "--out", str(tmp_path)]) == 2
    assert "Nowhere" in capsys.readouterr().err
    assert cli.main(["reproduce", "--workers", "0", "--out", str(tmp_path)]) == 2
    assert cli.main(["report", str(tmp_path / "nothing")]) == 2


def test_render_draws_a_run_and_animates_it(tmp_path, capsys):
    import openmm_granular as g

    p = g.hexagonal(20, 4, mass_disorder=0.3, seed=0)
    run = g.run_impulse(p, 0.01, steps=3000, interval=300, platform="Reference",
                        trajectory=tmp_path / "t.h5", output=tmp_path / "run.h5")
    movie = tmp_path / "run.gif"
    assert cli.main(["render", str(run.path), "--animate", str(movie)]) == 0
    png = tmp_path / "run_snapshots.png"
    assert png.stat().st_size > 10_000 and movie.stat().st_size > 10_000
    bare = g.run_impulse(p, 0.01, steps=300, interval=100, platform="Reference",
                         output=tmp_path / "bare.h5")
    assert cli.main(["render", str(bare.path)]) == 2
    assert "no trajectory" in capsys.readouterr().err
    assert cli.main(["render", str(run.path), "--animate", str(tmp_path / "x.avi")]) == 2


_STUB = '''
from pathlib import Path
from openmm_granular.paper import protocol

def main(name, argv):
    out = Path(argv[argv.index("--out") + 1])
    config = Path(argv[argv.index("--config") + 1])
    out.mkdir(parents=True, exist_ok=True)
    with open(out.parent / "started.log", "a") as log:  # the order the protocols started in
        log.write(name + "\\n")
    stem = protocol.output_name(name, "--quick" in argv)
    protocol.write_summary(out / f"{stem}.json", dict(protocol=name, quick="--quick" in argv,
                                                      parameters=dict(n=1), text=config.read_text()),
                           config=config, module=__name__)
    return 0
'''


def _stubs(tmp_path, monkeypatch, names=("alpha", "beta")):
    """Stub protocols (modules on sys.path, parameter files of their own)."""
    from openmm_granular.paper.registry import Protocol

    import os

    monkeypatch.syspath_prepend(str(tmp_path))  # here, and in Dask's worker processes:
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(tmp_path)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    protocols = []
    for name in names:
        module = f"stub_{name}_{tmp_path.name}"  # a name of this test's own
        (tmp_path / f"{module}.py").write_text(_STUB)
        config = tmp_path / f"{name}.toml"
        config.write_text('[run]\nplatform = "CPU"   # a comment\n')
        protocols.append(Protocol(name, "", "a stub", str(config), name, module))
    return protocols


def test_reproduce_runs_groups_side_by_side_and_applies_the_platform(tmp_path, monkeypatch):
    """The orchestration alone, on stub protocols: workers, platform, skip when done."""
    from openmm_granular.paper.reproduce import reproduce

    stubs = _stubs(tmp_path, monkeypatch)
    out = tmp_path / "out"
    result = reproduce(out, platform="Reference", workers=2, protocols=stubs)
    assert sorted(result["ran"]) == ["alpha", "beta"] and result["skipped"] == []
    summary = json.loads((out / "alpha" / "alpha-quick.json").read_text())
    assert 'platform = "Reference"   # a comment' in summary["text"]
    again = reproduce(out, protocols=stubs)
    assert again["ran"] == [] and sorted(again["skipped"]) == ["alpha", "beta"]
    # a summary whose key is not today's (made by other code, say) is made again
    path = out / "alpha" / "alpha-quick.json"
    summary = json.loads(path.read_text())
    path.write_text(json.dumps(dict(summary, key="older")))
    again = reproduce(out, protocols=stubs)
    assert again["ran"] == ["alpha"] and again["skipped"] == ["beta"]
    assert json.loads(path.read_text())["key"] == summary["key"]
    # a running scheduler's workers: the same code path as the local cluster
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        result = reproduce(tmp_path / "remote", protocols=stubs[:1],
                           scheduler=cluster.scheduler_address)
    assert result["ran"] == ["alpha"]
    assert (tmp_path / "remote" / "alpha" / "alpha-quick.json").exists()


def test_reproduce_on_dask_starts_the_longest_folders_first(tmp_path, monkeypatch):
    """One folder a worker at a time, the longest (its typical time at the size asked for)
    first, whatever the registry's order: on two workers the two longest start together,
    the third when one of them ends."""
    import dataclasses

    from openmm_granular.paper.reproduce import reproduce

    stubs = _stubs(tmp_path, monkeypatch, names=("alpha", "beta", "gamma"))
    alpha, beta, gamma = (dataclasses.replace(p, quick_seconds=q, full_seconds=f)
                          for p, q, f in zip(stubs, (10, 50, 30), (500, 100, 200)))
    for quick, longest, third in ((True, {"beta", "gamma"}, "alpha"),
                                  (False, {"alpha", "gamma"}, "beta")):
        out = tmp_path / ("quick" if quick else "full")
        reproduce(out, quick=quick, workers=2, protocols=[alpha, beta, gamma])
        started = (out / "started.log").read_text().split()
        assert set(started[:2]) == longest and started[2] == third


def test_the_time_left_of_a_two_worker_run_counts_the_work_running_beside():
    """The log of `reproduce --full --workers 2` of 2026-12-18/19
    (docs/results/reproduce-full-2026-12-18/timings.txt): when
    fig2a_inset ended (879 s), fluid_state had ~512 s left and five folders waited (676,
    388, 139, 64, 15 s, longest first); the run ended 967 s later.  Played out on two
    workers: 900 s (the ETA of the sum of the work left, as before, said 56 min)."""
    from openmm_granular.paper.reproduce import time_left

    waiting = [676.0, 388.0, 139.0, 64.0, 15.0]
    assert time_left([512.0], waiting, 2) == pytest.approx(900.0)
    assert time_left([512.0], waiting, 1) == pytest.approx(512.0 + sum(waiting))
    assert time_left([], [], 2) == 0.0
    with_three = time_left([512.0], waiting, 3)
    assert max(512.0, sum(waiting) / 2) <= with_three <= 900.0


def test_a_changed_parameter_or_protocol_module_remakes_that_summary_only(tmp_path,
                                                                         monkeypatch, caplog):
    """Edit one output folder's parameter file, then one protocol's module: each time that
    protocol runs again (the log says what changed) and the other is reused."""
    from openmm_granular.paper.reproduce import reproduce

    caplog.set_level("INFO", logger="openmm_granular")  # the log: the package's records
    stubs = _stubs(tmp_path, monkeypatch)
    out = tmp_path / "out"
    assert sorted(reproduce(out, protocols=stubs)["ran"]) == ["alpha", "beta"]
    config = out / "beta" / "beta.toml"
    config.write_text(config.read_text() + "ratios = [0.8, 1.25, 2.0]\n")
    caplog.clear()
    result = reproduce(out, protocols=stubs)
    assert result["ran"] == ["beta"] and result["skipped"] == ["alpha"]
    assert "beta: its summary was made from other params.config" in caplog.text
    assert "2.0" in json.loads((out / "beta" / "beta-quick.json").read_text())["text"]
    # the folder's edited file is kept (not overwritten by the protocol's own)
    assert "2.0" in config.read_text()
    module = tmp_path / f"{stubs[0].module}.py"
    module.write_text(module.read_text() + "\n# a change to the protocol's code\n")
    caplog.clear()
    result = reproduce(out, protocols=stubs)
    assert result["ran"] == ["alpha"] and result["skipped"] == ["beta"]
    assert "alpha: its summary was made from other code" in caplog.text
    assert {r.name for r in caplog.records if "its summary" in r.getMessage()} == {
        "openmm_granular.paper.reproduce"}
