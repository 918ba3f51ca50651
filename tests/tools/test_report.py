"""tools.report: with --json exactly one JSON object on stdout, the tables on stderr."""

import json

from tools.report import print_report


def test_json_goes_alone_to_stdout_and_the_tables_to_stderr(capsys):
    print_report("a | b\n1 | 2\n", {"x": 1.5}, as_json=True)
    out, err = capsys.readouterr()
    assert json.loads(out) == {"x": 1.5} and out.count("\n") == 1
    assert err == "a | b\n1 | 2\n"


def test_without_json_the_tables_go_to_stdout(capsys):
    print_report("a | b\n", {"x": 1}, as_json=False)
    out, err = capsys.readouterr()
    assert out == "a | b\n" and err == ""
