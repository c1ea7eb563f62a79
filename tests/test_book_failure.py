"""A notebook that raises must fail the book build (and so ``make book`` and CI).

A minimal book is laid out in tmp_path with the real ``_config.yml`` (copied verbatim, with
the files it refers to), a ``_toc.yml`` and one notebook, and built with the real
``scripts/build_book.sh`` (``BOOK_ROOT`` points it at that folder).  The same book with a
notebook that runs cleanly must build: the non-zero exit is then the notebook's doing.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import build_env, minimal_book

pytestmark = pytest.mark.book

MARKER = "deliberate failure raised by tests/test_book_failure.py"


def _make_book(root: Path, repo_root: Path, code: str) -> Path:
    import nbformat

    return minimal_book(root, repo_root, "broken",
                        [nbformat.v4.new_markdown_cell("# A chapter"), nbformat.v4.new_code_cell(code)])


def _build(root: Path, repo_root: Path) -> subprocess.CompletedProcess:
    env = build_env(repo_root)
    env["BOOK_ROOT"] = str(root)
    env.pop("BUILD_DIR", None)
    return subprocess.run(["bash", str(repo_root / "scripts" / "build_book.sh")], cwd=repo_root, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          stdin=subprocess.DEVNULL, timeout=600)


def test_a_raising_cell_fails_the_build(tmp_path, repo_root):
    book = _make_book(tmp_path / "failing", repo_root, f'print("before")\nraise RuntimeError("{MARKER}")')
    proc = _build(book, repo_root)
    tail = "\n".join(proc.stdout.splitlines()[-40:])
    assert proc.returncode != 0, f"the build succeeded although a cell raised:\n{tail}"
    assert MARKER in proc.stdout, f"the log does not show the notebook's error:\n{tail}"
    assert "book build FAILED" in proc.stdout


def test_the_same_book_with_a_clean_cell_builds(tmp_path, repo_root):
    book = _make_book(tmp_path / "clean", repo_root, 'print("fine")')
    proc = _build(book, repo_root)
    tail = "\n".join(proc.stdout.splitlines()[-40:])
    assert proc.returncode == 0, f"the control book failed to build:\n{tail}"
    assert (book / "_build" / "html" / "broken.html").is_file()


def test_real_config_raises_on_cell_errors(repo_root, tmp_path):
    """The configuration as jupyter-book resolves it for Sphinx, not just the YAML text: the
    repository's (force: a build by hand executes everything) and the build script's copy
    (cache: the build's own cache, which shipekf.book.execute empties and fills first)."""
    from jupyter_book.config import get_final_config

    from shipekf.book.execute import derived_config

    def resolved(path):
        return get_final_config(user_yaml=path, sourcedir=repo_root, cli_config={"latex_individualpages": False},
                                raise_on_invalid=True)[0]

    sphinx_config = resolved(repo_root / "_config.yml")
    assert sphinx_config["nb_execution_raise_on_error"] is True
    assert sphinx_config["nb_execution_allow_errors"] is False
    assert sphinx_config["nb_execution_mode"] == "force"
    copy = tmp_path / "_config.cache.yml"
    cache = tmp_path / "_build" / ".jupyter_cache"
    copy.write_text(yaml.safe_dump(derived_config(repo_root, cache), sort_keys=False), encoding="utf-8")
    built = resolved(copy)
    assert built["nb_execution_mode"] == "cache" and built["nb_execution_cache_path"] == str(cache.resolve())
    assert built["nb_execution_raise_on_error"] is True and built["nb_execution_allow_errors"] is False
    for key in ("nitpick_ignore_regex", "bibtex_bibfiles", "html_context", "numfig"):
        assert built[key] == sphinx_config[key], key
    config = yaml.safe_load((repo_root / "_config.yml").read_text(encoding="utf-8"))
    assert config["sphinx"]["config"]["nb_execution_raise_on_error"] is True
    script = (repo_root / "scripts" / "build_book.sh").read_text(encoding="utf-8")
    assert '"$PY" -m shipekf.book.execute "$CACHE" --config "$CONFIG" || status=$?' in script
    assert ('"$JB" build . --path-output "$PATH_OUTPUT" --config "$CONFIG" --all -W -n --keep-going'
            in script)
    assert script.index("shipekf.book.execute") < script.index('"$JB" build')
    assert "trap 'rm -rf \"$CACHE\" \"$CONFIG\"' EXIT" in script


def _helper_book(root: Path, repo_root: Path, value: str) -> Path:
    """A one-chapter book whose notebook prints VALUE from helper.py beside it (a stand-in
    for the package: the notebook's own text, and so its cache key, never changes)."""
    import nbformat

    if not root.exists():
        minimal_book(root, repo_root, "chapter", [
            nbformat.v4.new_markdown_cell("# A chapter"),
            nbformat.v4.new_code_cell("import importlib, helper\nprint('value=' + importlib.reload(helper).VALUE)")])
    (root / "helper.py").write_text(f"VALUE = {value!r}\n", encoding="utf-8")
    return root


def test_an_edit_outside_the_notebook_is_never_served_stale(tmp_path, repo_root):
    """The pitfall of jupyter-cache (its key ignores the package): build, edit helper.py,
    build again into the same folder; the second book shows the new value."""
    book = _helper_book(tmp_path / "helper", repo_root, "first")
    for value in ("first", "second"):
        _helper_book(book, repo_root, value)
        proc = _build(book, repo_root)
        assert proc.returncode == 0, proc.stdout[-3000:]
        html = (book / "_build" / "html" / "chapter.html").read_text(encoding="utf-8")
        assert f"value={value}" in html, f"the build after the edit to {value!r} did not show it"
        assert "1 notebooks executed" in proc.stdout
        assert not (book / "_build" / ".jupyter_cache").exists(), "the cache outlived the build"


def test_the_executor_runs_every_toc_notebook_and_rejects_bad_jobs(tmp_path, repo_root, monkeypatch):
    """Both notebooks run, and their kernels see that two run at once, with one BLAS thread each."""
    import nbformat

    from shipekf.book.execute import BLAS_THREAD_VARIABLES, main, toc_notebooks

    for k in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(k, raising=False)
    probe = "import os\nprint(1, os.environ.get('SHIPEKF_BOOK_PARALLEL'), os.environ.get('OPENBLAS_NUM_THREADS'))"
    book = minimal_book(tmp_path / "jobs", repo_root, "a", [nbformat.v4.new_code_cell(probe)])
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("print(2)")]), book / "b.ipynb")
    (book / "_toc.yml").write_text("format: jb-book\nroot: intro\nchapters:\n  - file: a\n  - file: b.ipynb\n",
                                   encoding="utf-8")
    assert toc_notebooks(book) == [book / "a.ipynb", book / "b.ipynb"]
    cache = book / "_build" / ".jupyter_cache"
    assert main([str(cache), "--root", str(book), "--jobs", "0"]) == 2
    assert not cache.exists()
    assert main([str(cache), "--root", str(book), "--jobs", "2"]) == 0
    from jupyter_cache import get_cache

    outputs = sorted(c["outputs"][0]["text"] for r in get_cache(str(cache)).list_cache_records()
                     for c in get_cache(str(cache)).get_cache_bundle(r.pk).nb.cells)
    assert outputs == ["1 2 1\n", "2\n"]


def test_notebook_pools_step_aside_while_notebooks_run_side_by_side(monkeypatch):
    from shipekf.book import notebook

    monkeypatch.delenv(notebook.PARALLEL_ENV, raising=False)
    import os
    assert notebook.workers(2) == min(2, os.cpu_count() or 1)
    monkeypatch.setenv(notebook.PARALLEL_ENV, "2")
    assert notebook.workers(2) == 1
    monkeypatch.setenv(notebook.PARALLEL_ENV, "1")
    assert notebook.workers(2) == min(2, os.cpu_count() or 1)
