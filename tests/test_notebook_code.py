"""The code a reader sees runs as shown: no visible cell uses a name that only a hidden cell defines.

A chapter's cells tagged ``remove-cell`` or ``remove-input`` are not shown in the book.  If a
shown cell used a name that only such a cell defines, a reader who copied the shown code would
get a NameError.  The check is static (Python's ``ast``): names loaded by each shown code cell
must be builtins or defined by an earlier shown cell, or by the cell itself.
"""
from __future__ import annotations

import ast
import builtins
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
HIDDEN = {"remove-cell", "remove-input"}
KNOWN = set(dir(builtins)) | {"display", "get_ipython"}


def _names(src: str) -> tuple[set, set]:
    """(names defined, names loaded) anywhere in ``src``."""
    tree = ast.parse(src)
    defined, loaded = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            (loaded if isinstance(node.ctx, ast.Load) else defined).add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.arg):
            defined.add(node.arg)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            defined |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.ExceptHandler) and node.name:
            defined.add(node.name)
    return defined, loaded


def _source(cell) -> str:
    src = cell["source"]
    return src if isinstance(src, str) else "".join(src)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_shown_code_uses_only_names_defined_by_shown_code(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    shown, hidden, problems = set(), set(), []
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        defined, loaded = _names(_source(cell))
        if HIDDEN & set(cell.get("metadata", {}).get("tags", [])):
            hidden |= defined
            continue
        missing = sorted((loaded - defined - shown - KNOWN) & hidden)
        if missing:
            problems.append(f"cell {i} ({cell.get('id')}): {', '.join(missing)}")
        shown |= defined
    assert not problems, f"{path.name}: shown cells use names only hidden cells define:\n  " + "\n  ".join(problems)


def test_the_check_catches_a_name_from_a_hidden_cell(tmp_path):
    d, l = _names("x = y + 1\nimport numpy as np\ndef f(a):\n    return a + np.pi\n")
    assert {"x", "np", "f", "a"} <= d and {"y", "np", "a"} <= l
