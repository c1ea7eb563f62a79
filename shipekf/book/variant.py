"""``python -m shipekf.book.variant SCENARIO BEAUFORT``: validate a book variant, print its name.

Used by ``make book SCENARIO=... BEAUFORT=...`` before anything is built: prints the folder
name under ``_build/`` (the scenario file's stem, ``beaufort<N>``, or both joined by ``-``), or
one error line and exit status 2.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from shipekf.sea.beaufort import check_beaufort
from shipekf.study.scenario import Scenario


def variant_name(scenario_file: str, beaufort: str) -> str:
    parts = []
    if scenario_file:
        Scenario.load(scenario_file)
        parts.append(re.sub(r"[^A-Za-z0-9_.-]", "_", Path(scenario_file).stem))
    if beaufort:
        parts.append(f"beaufort{check_beaufort(beaufort, from_text=True)}")
    if not parts:
        raise ValueError("give SCENARIO=file.toml and/or BEAUFORT=N")
    name = "-".join(parts)
    if name in ("html", "jupyter_execute", ".doctrees", "work"):
        raise ValueError(f"scenario name {name!r} collides with a build folder; rename the file")
    return name


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        print(variant_name(*(list(argv) + ["", ""])[:2]))
    except ValueError as exc:
        print(f"shipekf: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
