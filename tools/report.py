"""How an experiment command reports: its tables for a person, its result for a program.

With ``--json`` the command prints exactly one JSON object on stdout and the tables go to
stderr beside the progress; without it the tables go to stdout.
"""

from __future__ import annotations

import json
import sys
from typing import Any


def print_report(tables: str, result: dict[str, Any], *, as_json: bool) -> None:
    """Print ``tables`` and, with ``as_json``, ``result`` as the one JSON object on stdout."""
    if as_json:
        print(tables.rstrip("\n"), file=sys.stderr)
        print(json.dumps(result))
    else:
        print(tables.rstrip("\n"))
