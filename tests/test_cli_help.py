"""Every command's ``--help`` a new user types first: exit status 0 and what it must list.

Reduced units are not involved: these tests read the command line only.
"""

import argparse

import pytest

from openmm_granular import cli
from openmm_granular.paper import registry


def _commands():
    """Every subcommand of ``openmm-granular``, as its parser registers them."""
    parser = cli._parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sorted(sub.choices)


def test_every_command_is_listed_by_the_top_level_help(capsys):
    assert cli.main(["--help"]) == 0
    text = capsys.readouterr().out
    for name in _commands():
        assert name in text


@pytest.mark.parametrize("command", _commands())
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_every_command_help_exits_0(command, flag, capsys):
    assert cli.main([command, flag]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith(f"usage: openmm-granular {command}")
    assert "error" not in captured.err


def test_run_help_lists_every_protocol_with_its_figure(capsys):
    assert cli.main(["run", "--help"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for p in registry.PROTOCOLS:
        (row,) = [line for line in lines if line.split()[:1] == [p.name]]
        assert p.title in row and p.figure in row


def test_run_alone_is_a_usage_error_that_shows_the_protocols(capsys):
    assert cli.main(["run"]) == 2
    err = capsys.readouterr().err
    assert "fig2a" in err and "sound_damping" in err
    assert err.rstrip().endswith("name a protocol (see the list above)")


@pytest.mark.parametrize("name", registry.names())
def test_each_protocol_help_exits_0_and_names_its_options(name, capsys):
    assert cli.main(["run", name, "--help"]) == 0
    out = capsys.readouterr().out
    assert f"openmm-granular run {name}" in out
    for option in ("--quick", "--config", "--out"):
        assert option in out
