"""Shared pytest fixtures (keep this file light: no heavy imports at import time).

The end-to-end book build is the session fixture ``book_build``: it runs
``scripts/build_book.sh`` once, lazily, the first time a test asks for it (every test
module marked ``book`` reuses that one build), and fails that test with the log's tail
when the build fails.  ``book_html`` is its HTML folder.

``SHIPEKF_BOOK_PREBUILT=1`` reuses the build already in ``_build`` instead (for iterating on
the book tests only: nothing checks that it is up to date).
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """Absolute path of the repository root (where pyproject.toml lives)."""
    return REPO_ROOT


def build_env(repo_root: Path = REPO_ROOT) -> dict:
    """The environment the book build runs in: this one, Agg backend, this venv if it has
    jupyter-book, no scenario overrides (SCENARIO, BEAUFORT, SHIPEKF_*) leaking in from
    the caller: the session builds the paper's book into ``_build/html``."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("SHIPEKF_") and k not in ("SCENARIO", "BEAUFORT")}
    env["MPLBACKEND"] = "Agg"
    env.setdefault("PYTHONHASHSEED", "0")
    venv_bin = Path(sys.executable).parent
    if (venv_bin / "jupyter-book").exists():
        env["VENV"] = str(venv_bin.parent)
    return env


def minimal_book(root: Path, repo_root: Path, chapter: str, cells: list) -> Path:
    """Lay out a one-chapter book in ``root`` with the real ``_config.yml`` (and the files it
    refers to), an ``intro.md`` and the notebook ``<chapter>.ipynb`` made of ``cells``
    (nbformat cells), for ``scripts/build_book.sh`` with ``BOOK_ROOT=root``."""
    import shutil

    import nbformat
    import yaml

    root.mkdir()
    shutil.copy(repo_root / "_config.yml", root / "_config.yml")
    config = yaml.safe_load((repo_root / "_config.yml").read_text(encoding="utf-8"))
    for bib in config.get("bibtex_bibfiles", []):
        (root / bib).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(repo_root / bib, root / bib)
    for folder in (config.get("sphinx", {}).get("local_extensions") or {}).values():
        shutil.copytree(repo_root / folder, root / folder, dirs_exist_ok=True)
    (root / "_toc.yml").write_text(f"format: jb-book\nroot: intro\nchapters:\n  - file: {chapter}\n",
                                   encoding="utf-8")
    (root / "intro.md").write_text("# A minimal book\n\nOne chapter follows.\n", encoding="utf-8")
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python", "name": "python3"}
    nb.cells = list(cells)
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"cell-{i}"
    nbformat.write(nb, root / f"{chapter}.ipynb")
    return root


SOURCE_GLOBS = ("shipekf/**/*.py", "notebooks/**/*.ipynb", "book/**/*", "data/**/*", "_config.yml", "_toc.yml")


def source_digest(repo_root: Path = REPO_ROOT) -> str:
    """SHA-256 of everything a book build reads (package, notebooks, pages, data, config).

    Tests that compare a later computation with the session's build check it is unchanged,
    so that an edit made while the suite runs is reported as such, not as a difference."""
    h = hashlib.sha256()
    files = sorted({p for g in SOURCE_GLOBS for p in repo_root.glob(g)
                    if p.is_file() and ".ipynb_checkpoints" not in p.parts and "__pycache__" not in p.parts})
    for path in files:
        h.update(path.relative_to(repo_root).as_posix().encode() + b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()


def _build_dir(repo_root: Path) -> Path:
    build_dir = Path(os.environ.get("BUILD_DIR", "_build"))
    return build_dir if build_dir.is_absolute() else repo_root / build_dir


@dataclass(frozen=True)
class BookBuild:
    """The one book build of the test session.

    Attributes
    ----------
    root : Path
        The book's root (the repository root).
    build_dir : Path
        ``_build``: holds ``html/``, ``jupyter_execute/`` and ``book-build.log``.
    sources : str
        :func:`source_digest` when the build started ("" for a reused build).
    """

    root: Path
    build_dir: Path
    sources: str = ""  # source_digest() when the build started

    @property
    def html(self) -> Path:
        return self.build_dir / "html"

    @property
    def jupyter_execute(self) -> Path:
        """Executed notebooks (``<docname>.ipynb``) and their glue (``<docname>.glue.json``)."""
        return self.build_dir / "jupyter_execute"

    @property
    def log(self) -> Path:
        return self.build_dir / "book-build.log"

    @property
    def screenshots(self) -> Path:
        return self.build_dir / "screenshots"

    def pages(self) -> list[Path]:
        """Every built HTML page (theme templates under ``_static`` excluded)."""
        return sorted(p for p in self.html.rglob("*.html") if "_static" not in p.relative_to(self.html).parts)

    def glue(self) -> dict[str, dict]:
        """``{docname: {key: mime bundle}}`` of every executed notebook that glues values.

        The bundle is MyST-NB's ``data`` dict (``{"text/plain": "13.8"}``, ...).
        """
        out = {}
        for path in sorted(self.jupyter_execute.rglob("*.glue.json")):
            docname = path.relative_to(self.jupyter_execute).as_posix()[: -len(".glue.json")]
            data = json.loads(path.read_text(encoding="utf-8"))
            out[docname] = {key: value["data"] for key, value in data.items()}
        return out


@pytest.fixture(scope="session")
def book_build(repo_root: Path) -> BookBuild:
    """Build the book once per session (every notebook executed, ``-W -n``)."""
    build_dir = _build_dir(repo_root)
    sources = source_digest(repo_root)
    if os.environ.get("SHIPEKF_BOOK_PREBUILT") == "1":
        build = BookBuild(root=repo_root, build_dir=build_dir, sources="")
        assert (build.html / "index.html").is_file(), f"SHIPEKF_BOOK_PREBUILT=1 but {build.html} has no book"
        return build
    proc = subprocess.run(
        ["bash", "scripts/build_book.sh"],
        cwd=repo_root,
        env=build_env(repo_root),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    build_dir.mkdir(parents=True, exist_ok=True)
    build = BookBuild(root=repo_root, build_dir=build_dir, sources=sources)
    build.log.write_text(proc.stdout, encoding="utf-8")
    tail = "\n".join(proc.stdout.splitlines()[-60:])
    assert proc.returncode == 0, (
        f"book build failed with exit status {proc.returncode}; full log in {build.log}\n{tail}"
    )
    return build


@pytest.fixture(scope="session")
def book_html(book_build: BookBuild) -> Path:
    """The HTML output of the session's book build."""
    return book_build.html
