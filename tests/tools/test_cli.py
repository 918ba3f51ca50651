"""The `mrmc` front door: every subcommand in the table imports and answers --help."""

import importlib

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
