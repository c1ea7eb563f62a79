"""The package's layout and its one-rule guarantees.

* The import-linter contracts of ``pyproject.toml`` are real: a copy of the package with one
  upward import (a filter importing the sea) breaks them.
* A scenario file plus a Beaufort number means one sea everywhere: the book variant built by
  ``scripts/build_book.sh`` (``make book SCENARIO=f.toml BEAUFORT=8``), ``shipekf run`` with
  ``--scenario f.toml --beaufort 8`` and the API's :meth:`shipekf.Scenario.at_beaufort` give
  the same Hs, bit for bit.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import build_env, minimal_book

from shipekf import Scenario

MARK = "HS_REPR="


def _lint(root: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("lint-imports")
    return subprocess.run([str(exe), "--config", str(root / "pyproject.toml")], cwd=root,
                          env={**build_env(), "PYTHONPATH": str(root)}, capture_output=True, text=True,
                          timeout=300)


def test_import_contracts_catch_an_upward_import(tmp_path, repo_root):
    root = tmp_path / "copy"
    root.mkdir()
    shutil.copy(repo_root / "pyproject.toml", root / "pyproject.toml")
    shutil.copytree(repo_root / "shipekf", root / "shipekf", ignore=shutil.ignore_patterns("__pycache__"))
    clean = _lint(root)
    assert clean.returncode == 0, clean.stdout[-2000:]
    ekf = root / "shipekf" / "filters" / "ekf.py"
    ekf.write_text(ekf.read_text() + "\nfrom shipekf.sea import waves  # noqa: E402,F401 (a deliberate breach)\n")
    broken = _lint(root)
    assert broken.returncode != 0
    assert "Oracle-free filters" in broken.stdout and "BROKEN" in broken.stdout


def _tiny_book(root: Path, repo_root: Path) -> None:
    """A one-chapter book with the real _config.yml whose notebook prints the Hs it was given."""
    import nbformat

    params = nbformat.v4.new_code_cell("scenario_file = None\nbeaufort = None\nseed = None")
    params.metadata["tags"] = ["parameters"]
    minimal_book(root, repo_root, "sea", [
        nbformat.v4.new_markdown_cell("# The sea"), params,
        nbformat.v4.new_code_cell("from shipekf.book.notebook import setup\n"
                                  "scenario, seed = setup(scenario_file, beaufort, seed)\n"
                                  f"print('{MARK}' + repr(scenario.sea.Hs))")])


def _hs(text: str) -> float:
    found = set(re.findall(re.escape(MARK) + r"([0-9.e+-]+)", text))
    assert len(found) == 1, found
    return float(found.pop())


@pytest.mark.book
def test_book_variant_cli_and_api_give_the_same_sea(tmp_path, repo_root):
    scenario_file = tmp_path / "gamma2.toml"
    scenario_file.write_text("name = 'gamma2'\n[sea]\ngamma = 2.0\n", encoding="utf-8")
    api = Scenario.load(scenario_file).at_beaufort(8).sea.Hs
    assert api != Scenario.paper().at_beaufort(8).sea.Hs   # the file's gamma is kept, not the paper's

    book = tmp_path / "book"
    _tiny_book(book, repo_root)
    env = build_env(repo_root)
    env.update(BOOK_ROOT=str(book), SCENARIO=str(scenario_file), BEAUFORT="8")
    env.pop("BUILD_DIR", None)
    proc = subprocess.run(["bash", str(repo_root / "scripts" / "build_book.sh")], cwd=repo_root, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          stdin=subprocess.DEVNULL, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:]
    html = book / "_build" / "gamma2-beaufort8" / "html" / "sea.html"
    book_hs = _hs(html.read_text(encoding="utf-8"))

    out = tmp_path / "run.ipynb"
    run = subprocess.run([str(Path(sys.executable).with_name("shipekf")), "run", str(book / "sea.ipynb"),
                          "--scenario", str(scenario_file), "--beaufort", "8", "-o", str(out)],
                         env=build_env(repo_root), capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    nb = json.loads(out.read_text())
    cli_hs = _hs("".join("".join(o.get("text", "")) for c in nb["cells"] for o in c.get("outputs", [])))

    assert book_hs == cli_hs == api


def test_prose_helpers_say_what_the_numbers_say():
    from shipekf.book.notebook import count_text, range_text

    assert range_text(1.00242, 1.002421, ".4f") == "1.0024"
    assert range_text(1.0, 2.0, ".1f") == "between 1.0 and 2.0"
    assert count_text(0, "seed has", "seeds have", only=True) == "no seed has"
    assert count_text(1, "seed has", "seeds have", only=True) == "only 1 seed has"
    assert count_text(3, "seed has", "seeds have") == "3 seeds have"
