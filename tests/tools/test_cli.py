"""The `mrmc` front door: every subcommand in the table imports and answers --help."""

import argparse
import importlib
import re

import pytest

from tools import cli


@pytest.mark.parametrize("path", sorted(cli.COMMANDS), ids=lambda p: " ".join(p))
def test_every_command_module_has_the_command_interface(path):
    module = importlib.import_module(cli.COMMANDS[path][0])
    assert callable(module.add_arguments) and callable(module.main)


@pytest.mark.parametrize("path", sorted(cli.COMMANDS), ids=lambda p: " ".join(p))
def test_every_command_answers_help(path, capsys):
    with pytest.raises(SystemExit) as done:
        cli.main([*path, "--help"])
    assert done.value.code == 0
    assert "usage: mrmc" in capsys.readouterr().out


def test_no_command_prints_usage_and_exits_2(capsys):
    assert cli.main([]) == 2


_RST = re.compile(r"``|:(class|func|mod|meth|data|attr|ref):`")


def _command_parser(path: tuple[str, ...]) -> argparse.ArgumentParser:
    parser, _ = cli._build_parser(list(path))
    for word in path:
        subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = subparsers.choices[word]
    return parser


@pytest.mark.parametrize("path", sorted(cli.COMMANDS), ids=lambda p: " ".join(p))
def test_every_option_has_help_and_no_text_has_rst_markup(path):
    parser = _command_parser(path)
    assert parser.description and not _RST.search(parser.description), parser.description
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        assert action.help and action.help != argparse.SUPPRESS, f"mrmc {' '.join(path)} {name} has no help text"
        assert not _RST.search(action.help), f"mrmc {' '.join(path)} {name}: RST markup in {action.help!r}"


def test_a_ctrl_c_while_the_command_still_loads_exits_130_quietly(monkeypatch, capsys):
    """A group's Ctrl-C can reach a child (the demo's teleop) while it is still importing its
    command: that is an interrupted run (130), not a traceback."""
    def interrupted(name):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.importlib, "import_module", interrupted)
    try:
        code = cli.main(["demo", "--seconds", "1"])
    except KeyboardInterrupt:
        pytest.fail("the Ctrl-C escaped mrmc's main: a traceback on the terminal")
    assert code == 130
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err
