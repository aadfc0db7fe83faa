"""The package's messages are logging records; the command shows them as before, or fewer.

Also the switches of the progress bars: ``--no-progress`` (and ``--quiet``) on ``sweep``,
``reproduce`` and ``run NAME``.
"""

import json
import logging
import re

import pytest

from openmm_granular import cli
from openmm_granular.workflow.messages import PACKAGE, console, console_level

#: The time stamp that opens every line the command shows.
STAMP = r"^\[\d\d:\d\d:\d\d\] "


def _spec(tmp_path, values="{start = 0.0, stop = 0.2, num = 101}"):
    """A sweep spec; by default of 101 runs, refused (``--max-runs 100``) before any."""
    path = tmp_path / "spec.toml"
    path.write_text(f'[sweep]\nout = "{tmp_path / "out"}"\nseeds = [0]\n[base]\n'
                    f'packing = "hexagonal"\nnx = 40\nny = 4\nimpact_speed = 0.01\n'
                    f'duration = 60.0\n[vary]\nmass_disorder = {values}\n')
    return path


def test_the_package_shows_nothing_by_itself_as_a_library_should():
    root = logging.getLogger(PACKAGE)
    assert any(isinstance(h, logging.NullHandler) for h in root.handlers)
    assert console_level() is None and root.level == logging.NOTSET


def test_a_library_users_logging_config_receives_the_packages_records(tmp_path, caplog,
                                                                      capsys):
    from openmm_granular.workflow.store import Key, Store
    from openmm_granular.workflow.sweep import sweep

    caplog.set_level(logging.INFO, logger=PACKAGE)
    with pytest.raises(ValueError, match="more than max_runs = 100"):
        sweep(_spec(tmp_path), max_runs=100)
    [record] = [r for r in caplog.records if "101 runs" in r.getMessage()]
    assert record.name == "openmm_granular.workflow.sweep" and record.levelno == logging.INFO
    store, key = Store(tmp_path / "store"), Key("summary", "x", dict(a=1))
    for _ in range(2):
        store.fetch(key, lambda: dict(a=1), suffix=".json", load=lambda p: json.loads(
            p.read_text()), save=lambda value, p: p.write_text(json.dumps(value)))
    lines = [r.getMessage() for r in caplog.records
             if r.name == "openmm_granular.workflow.store"]
    assert [line.split(": ")[1].split(" ")[0] for line in lines] == ["making", "reused"]
    assert capsys.readouterr().err == ""  # nothing printed by the package itself


def test_the_command_shows_its_lines_as_before_quiet_fewer_verbose_more(tmp_path, capsys):
    spec = str(_spec(tmp_path))
    info = STAMP + r"sweep: 101 runs \(101 combinations × 1 seeds\), 9.7e\+05 grain·τ"
    refused = "openmm-granular: error: the sweep has 101 runs, more than max_runs = 100"
    assert cli.main(["sweep", spec, "--max-runs", "100"]) == 2
    err = capsys.readouterr().err
    assert re.search(info, err, re.M) and refused in err and "debug:" not in err
    assert cli.main(["--quiet", "sweep", spec, "--max-runs", "100"]) == 2
    err = capsys.readouterr().err
    assert "101 runs (" not in err and refused in err  # errors still say why
    assert cli.main(["--verbose", "sweep", spec, "--max-runs", "100"]) == 2
    err = capsys.readouterr().err
    assert re.search(info, err, re.M) and re.search(STAMP + "debug: sweep: into ", err, re.M)
    assert "101 values, 0.0 ... 0.2" in err  # a long list by its ends
    # the command's handler and level go with it
    assert console_level() is None and logging.getLogger(PACKAGE).level == logging.NOTSET
    assert cli.main(["--quiet", "--verbose", "platforms"]) == 2
    assert "not allowed with" in capsys.readouterr().err


def test_the_console_lines_name_any_level_but_info_and_overlap_on_one_handler(capsys):
    log = logging.getLogger("openmm_granular.somewhere")
    outer, inner = console(logging.INFO), console(logging.DEBUG)
    outer.__enter__()
    assert console_level() == logging.INFO
    inner.__enter__()  # one handler already: its level stays
    log.debug("hidden")
    outer.__exit__(None, None, None)  # the first block ends before the second (threads)
    log.info("progress")  # still shown: the second block holds the handler
    log.warning("trouble")
    inner.__exit__(None, None, None)
    log.warning("after the blocks")  # the NullHandler only: not shown
    assert console_level() is None and logging.getLogger(PACKAGE).level == logging.NOTSET
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2 and re.match(STAMP + "progress$", lines[0])
    assert re.match(STAMP + "warning: trouble$", lines[1])


def test_sweep_and_reproduce_switch_their_progress_bars_off(tmp_path, monkeypatch, capsys):
    import openmm_granular.paper.reproduce as reproduce_module
    import openmm_granular.workflow.sweep as sweep_module

    seen = []

    def sweep(spec, **options):
        seen.append(("sweep", options["progress"]))
        return []

    def reproduce(out, **options):
        seen.append(("reproduce", options["progress"]))
        raise ValueError("stopped here")

    monkeypatch.setattr(sweep_module, "sweep", sweep)
    monkeypatch.setattr(reproduce_module, "reproduce", reproduce)
    spec = str(_spec(tmp_path, "[0.1]"))
    for argv in (["sweep", spec], ["sweep", spec, "--no-progress"], ["--quiet", "sweep", spec],
                 ["reproduce"], ["reproduce", "--no-progress"], ["-q", "reproduce"]):
        cli.main(argv)
    assert seen == [("sweep", True), ("sweep", False), ("sweep", False),
                    ("reproduce", True), ("reproduce", False), ("reproduce", False)]


def test_reproduce_and_run_pass_no_progress_to_each_protocol(tmp_path, monkeypatch):
    from openmm_granular.paper import figure2, protocol, registry
    from openmm_granular.paper import reproduce as reproduce_module

    argvs = []
    monkeypatch.setattr(registry, "run", lambda p, argv=None: argvs.append(list(argv)) or 0)
    monkeypatch.setattr(reproduce_module, "write_report", lambda out: {})
    reproduce_module.reproduce(tmp_path / "r", only="fig2a,snapshots", progress=False)
    assert len(argvs) == 2 and all(a[-1] == "--no-progress" for a in argvs)
    argvs.clear()
    reproduce_module.reproduce(tmp_path / "r", only="fig2a")
    assert len(argvs) == 1 and "--no-progress" not in argvs[0]
    argvs.clear()
    assert cli.main(["--quiet", "run", "fig2a", "--quick"]) == 0
    assert cli.main(["run", "fig2a", "--quick"]) == 0
    assert argvs == [["--quick", "--no-progress"], ["--quick"]]
    # every protocol takes the option; Fig. 2's hands it to its runs
    monkeypatch.undo()
    progress = []
    monkeypatch.setattr(figure2, "run_protocol",
                        lambda *args, **options: progress.append(options["progress"]))
    for extra in ([], ["--no-progress"]):
        figure2.main("fig2a", ["--quick", "--out", str(tmp_path / "f"), *extra])
    assert progress == [True, False]
    assert protocol.parser("snapshots").parse_args(
        ["--no-progress", "--out", str(tmp_path / "s")]).no_progress
