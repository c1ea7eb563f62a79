"""A notebook that raises must fail the book build (and so ``make book`` and CI).

A minimal book is laid out in tmp_path with the real ``_config.yml`` (copied verbatim, with
the files it refers to), a ``_toc.yml`` and one notebook, and built with the real
``scripts/build_book.sh`` (``BOOK_ROOT`` points it at that folder).  The same book with a
notebook that runs cleanly must build: the non-zero exit is then the notebook's doing.
"""
from __future__ import annotations

import os
import subprocess
import sys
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


def test_bad_jobs_stop_the_build_before_anything_runs(tmp_path, repo_root):
    """A bad SHIPEKF_BOOK_JOBS is bad input: exit 2 and its one-line message, before Sphinx starts."""
    book = _make_book(tmp_path / "jobs", repo_root, 'print("fine")')
    env = build_env(repo_root)
    env.update(BOOK_ROOT=str(book), SHIPEKF_BOOK_JOBS="x")
    env.pop("BUILD_DIR", None)
    proc = subprocess.run(["bash", str(repo_root / "scripts" / "build_book.sh")], cwd=repo_root, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          stdin=subprocess.DEVNULL, timeout=600)
    assert proc.returncode == 2, proc.stdout[-2000:]
    assert "SHIPEKF_BOOK_JOBS = 'x' must be a whole number >= 1" in proc.stdout
    assert "Traceback" not in proc.stdout and "Running Sphinx" not in proc.stdout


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
    assert '"$PY" -m shipekf.book.execute "$CACHE" --config "$CONFIG" --config-only || status=$?' in script
    assert '"$PY" -m shipekf.book.execute "$CACHE" --ready "$READY" &' in script
    assert ('SHIPEKF_BOOK_READY="$READY" SHIPEKF_BOOK_EXECUTOR_PID="$EXEC_PID" \\\n'
            '        "$JB" build . --path-output "$PATH_OUTPUT" --config "$CONFIG" --all -W -n --keep-going'
            in script)
    assert script.index("--ready") < script.index('"$JB" build')
    assert 'wait "$EXEC_PID" || exec_status=$?' in script
    assert 'rm -rf "$CACHE" "$CONFIG" "$READY"' in script and "trap cleanup EXIT" in script
    assert config["sphinx"]["local_extensions"]["await_notebooks"] == "book/_ext"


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


def _await_module(repo_root: Path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("await_notebooks", repo_root / "book" / "_ext" / "await_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_sphinx_waits_for_each_notebook_and_stops_at_a_failed_or_missing_one(tmp_path, repo_root):
    """await_notebooks.wait_for: returns at the notebook's ok mark (written while it waits),
    and raises, naming the notebook, at a failed mark, at DONE without a mark, and when the
    executor's process is gone."""
    import threading

    from sphinx.errors import ExtensionError

    mod = _await_module(repo_root)
    ready = tmp_path / "ready"
    (ready / "notebooks").mkdir(parents=True)
    timer = threading.Timer(0.3, lambda: (ready / "notebooks" / "a.ipynb.ok").write_text(""))
    timer.start()
    mod.wait_for(ready, "notebooks/a.ipynb", os.getpid(), poll=0.01)
    timer.join()
    (ready / "notebooks" / "b.ipynb.failed").write_text("Traceback ...")
    with pytest.raises(ExtensionError, match=r"notebooks/b\.ipynb failed to execute"):
        mod.wait_for(ready, "notebooks/b.ipynb", os.getpid(), poll=0.01)
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    with pytest.raises(ExtensionError, match=rf"pid {gone.pid}\) stopped before notebook notebooks/c\.ipynb"):
        mod.wait_for(ready, "notebooks/c.ipynb", gone.pid, poll=0.01)
    (ready / "DONE").write_text("")
    with pytest.raises(ExtensionError, match=r"notebooks/c\.ipynb was not executed"):
        mod.wait_for(ready, "notebooks/c.ipynb", os.getpid(), poll=0.01)
    mod.wait_for(ready, "notebooks/a.ipynb", None)           # already there


def test_execution_order_is_sphinx_order_with_the_slow_last_chapters_first(tmp_path):
    from shipekf.book.execute import execution_order

    names = ["notebooks/02.ipynb", "book/status.ipynb", "notebooks/01.ipynb", "notebooks/10.ipynb",
             "notebooks/09.ipynb"]
    paths = [tmp_path / n for n in names]

    def order(jobs):
        return [p.relative_to(tmp_path).as_posix() for p in execution_order(paths, tmp_path, jobs)]

    assert order(2) == ["notebooks/10.ipynb", "notebooks/09.ipynb", "book/status.ipynb", "notebooks/01.ipynb",
                        "notebooks/02.ipynb"]
    assert order(1) == ["notebooks/10.ipynb", "book/status.ipynb", "notebooks/01.ipynb", "notebooks/02.ipynb",
                        "notebooks/09.ipynb"]
    assert sorted(order(9)) == sorted(names) and order(9)[0] == "notebooks/10.ipynb"
    assert execution_order(paths[:1], tmp_path, 2) == paths[:1]


def test_a_notebook_over_its_time_limit_fails_by_name_and_its_kernel_is_stopped(tmp_path, repo_root, monkeypatch):
    """SHIPEKF_BOOK_TIMEOUT seconds for a whole notebook: one whose cells each finish well within
    the per-cell timeout but that runs on past the limit is stopped there, marked failed with a
    message naming it, and the other notebook of the book still runs; a bad limit is bad input."""
    import time

    import nbformat

    from shipekf.book.execute import main

    book = minimal_book(tmp_path / "slow", repo_root, "quick", [nbformat.v4.new_code_cell("print('fine')")])
    slow = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import time\ntime.sleep(1)")
                                           for _ in range(60)])
    nbformat.write(slow, book / "slow.ipynb")
    (book / "_toc.yml").write_text("format: jb-book\nroot: intro\nchapters:\n  - file: quick\n  - file: slow\n",
                                   encoding="utf-8")
    cache, ready = book / "_build" / ".jupyter_cache", book / "_build" / "ready"
    monkeypatch.setenv("SHIPEKF_BOOK_TIMEOUT", "x")
    assert main([str(cache), "--root", str(book)]) == 2 and not cache.exists()
    import psutil

    def kernels():
        return {p.pid for p in psutil.process_iter(["cmdline"]) if "ipykernel_launcher" in " ".join(p.info["cmdline"] or [])}

    before = kernels()
    monkeypatch.setenv("SHIPEKF_BOOK_TIMEOUT", "8")
    start = time.perf_counter()
    assert main([str(cache), "--root", str(book), "--jobs", "2", "--ready", str(ready)]) == 1
    assert time.perf_counter() - start < 45.0
    message = (ready / "slow.ipynb.failed").read_text(encoding="utf-8")
    assert "notebook slow.ipynb timed out: still running after 8 s" in message and "SHIPEKF_BOOK_TIMEOUT" in message
    assert (ready / "quick.ipynb.ok").is_file()
    deadline = time.perf_counter() + 10.0
    while kernels() - before and time.perf_counter() < deadline:
        time.sleep(0.2)
    assert not kernels() - before, "a stopped notebook's kernel is still running"


def test_the_executor_marks_each_notebook_and_the_end(tmp_path, repo_root):
    """--config-only writes the configuration and executes nothing; --ready marks the clean
    notebook ok, the raising one failed (with its traceback) and the run DONE."""
    import nbformat
    import yaml

    from shipekf.book.execute import main

    book = minimal_book(tmp_path / "marks", repo_root, "good", [nbformat.v4.new_code_cell("print('fine')")])
    (book / "sub").mkdir()
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(f"raise RuntimeError('{MARKER}')")]),
                   book / "sub" / "bad.ipynb")
    (book / "_toc.yml").write_text("format: jb-book\nroot: intro\nchapters:\n  - file: good\n  - file: sub/bad\n",
                                   encoding="utf-8")
    cache, config, ready = book / "_build" / ".jupyter_cache", book / "_build" / "c.yml", book / "_build" / "ready"
    (book / "_build").mkdir()
    assert main([str(cache), "--root", str(book), "--config-only"]) == 2          # needs --config
    assert main([str(cache), "--root", str(book), "--config", str(config), "--config-only", "--jobs", "0"]) == 2
    assert not config.exists()
    assert main([str(cache), "--root", str(book), "--config", str(config), "--config-only"]) == 0
    assert yaml.safe_load(config.read_text(encoding="utf-8"))["execute"]["execute_notebooks"] == "cache"
    assert not cache.exists() and not ready.exists()
    assert main([str(cache), "--root", str(book), "--jobs", "2", "--ready", str(ready)]) == 1
    assert (ready / "good.ipynb.ok").is_file() and not (ready / "good.ipynb.failed").exists()
    assert MARKER in (ready / "sub" / "bad.ipynb.failed").read_text(encoding="utf-8")
    assert not (ready / "sub" / "bad.ipynb.ok").exists()
    assert (ready / "DONE").is_file()
    assert not list(ready.rglob("*.tmp"))
