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


# Asks the OpenBLAS that numpy loaded for its thread count (``threads``; -1: no such library).
_OPENBLAS_THREADS_IN_THIS_PROCESS = (
    "import glob, ctypes, os\n"
    "import numpy\n"
    "libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), os.pardir, 'numpy.libs', '*openblas*'))\n"
    "get = [getattr(ctypes.CDLL(l), n) for l in libs for n in ('scipy_openblas_get_num_threads64_',"
    " 'openblas_get_num_threads64_', 'openblas_get_num_threads') if hasattr(ctypes.CDLL(l), n)]\n"
    "threads = get[0]() if get else -1\n")


def _blas_threads_in_a_fresh_interpreter(env: dict[str, str]) -> int:
    """OpenBLAS's thread count in a new Python that runs the CLI's start then loads numpy."""
    import os
    import subprocess
    import sys

    code = ("from tools import cli\n"
            "cli.one_blas_thread()\n" + _OPENBLAS_THREADS_IN_THIS_PROCESS + "print(threads)\n")
    clean = {k: v for k, v in os.environ.items() if k not in cli.BLAS_THREAD_VARIABLES}
    out = subprocess.run([sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True,
                         timeout=60, check=True)
    n = int(out.stdout.strip().splitlines()[-1])
    if n < 0:
        pytest.skip("this numpy build has no OpenBLAS library to ask")
    return n


def test_a_command_runs_one_blas_thread_unless_the_user_chose_a_count():
    import os

    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: OpenBLAS starts one thread anyway")
    assert _blas_threads_in_a_fresh_interpreter({}) == 1
    assert _blas_threads_in_a_fresh_interpreter({"OPENBLAS_NUM_THREADS": "2"}) == 2
    assert _blas_threads_in_a_fresh_interpreter({"OMP_NUM_THREADS": "2"}) == 2


def test_main_sets_one_blas_thread_before_any_command_loads(monkeypatch):
    import os

    for v in cli.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    assert cli.main([]) == 2
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    cli.main([])
    assert "OPENBLAS_NUM_THREADS" not in os.environ


def test_the_suite_itself_runs_one_blas_thread_as_the_commands_do():
    import os

    if os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        pytest.skip("the suite was started with its own BLAS thread count")
    code = _OPENBLAS_THREADS_IN_THIS_PROCESS
    namespace: dict = {}
    exec(code, namespace)
    n = namespace["threads"]
    if n < 0:
        pytest.skip("this numpy build has no OpenBLAS library to ask")
    assert n == 1
