"""Execute every notebook of the book at once, on all cores, into the build's jupyter-cache.

``scripts/build_book.sh`` first writes the build's configuration (``python -m
shipekf.book.execute CACHE --config CONFIG --config-only``: ``_config.yml`` with
``execute_notebooks: cache`` and that cache, :func:`derived_config`), then starts ``python -m
shipekf.book.execute CACHE --ready READY`` and ``jupyter-book build --config CONFIG`` side by
side.  The executor empties ``CACHE`` (the build's own ``<BUILD_DIR>/.jupyter_cache``),
executes each notebook named in ``_toc.yml`` from scratch in its own kernel, several at a
time (:func:`execute_all`), stores each executed notebook in the cache and marks it in
``READY`` (``<path>.ok``, or ``<path>.failed`` when a cell raised; ``DONE`` at the end).
Sphinx reads the pages meanwhile, and each notebook once it is marked (the book's
``await_notebooks`` extension waits for the mark before myst-nb looks the notebook up), so
its reading, one process, overlaps the executions instead of following them.  Every build
still executes every notebook from scratch: the cache is emptied first and holds only this
build's executions, so nothing stale is ever served and an edit to the package is always
seen.  ``_config.yml`` itself keeps ``execute_notebooks: force``: a ``jupyter-book build``
run by hand executes every notebook itself and reads no cache.

Failure rules are those of the build: a cell that raises fails this step, which prints the
notebook's traceback and exits 1, and Sphinx stops at that notebook with an error naming it
(and the build script then fails); a notebook the executor finished without caching, or an
executor that died, stops Sphinx the same way, so myst-nb never executes a notebook itself.
Each notebook runs as myst-nb's cache mode runs it (nbclient's ``NotebookClient``: the
notebook's folder as working directory, the configuration's timeout per cell, errors not
allowed), in a new kernel started as a new program, and within a time limit of its own
(:data:`NOTEBOOK_TIMEOUT`, or ``SHIPEKF_BOOK_TIMEOUT`` seconds): a notebook still running then
is stopped, its kernel shut down, and it fails, by name, like a notebook whose cell raised.

Jobs: ``--jobs``, else the ``SHIPEKF_BOOK_JOBS`` environment variable, else the number of
cores.  Order: :func:`execution_order` (Sphinx reads in sorted order, and the later chapters
are the slow ones).
"""
from __future__ import annotations

import argparse
import asyncio
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

__all__ = ["toc_notebooks", "execution_order", "execute_all", "derived_config", "main", "NOTEBOOK_TIMEOUT",
           "TIMEOUT_ENV", "notebook_timeout"]


def toc_notebooks(root: Path) -> list[Path]:
    """The notebooks (``.ipynb``) named in ``root/_toc.yml``, in toc order."""
    import yaml

    toc = yaml.safe_load((root / "_toc.yml").read_text(encoding="utf-8"))
    names: list[str] = []

    def walk(node):
        if isinstance(node, dict):
            for key in ("root", "file"):
                if isinstance(node.get(key), str):
                    names.append(node[key])
            for value in node.values():
                if isinstance(value, (list, dict)):
                    walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(toc)
    out = []
    for name in names:
        path = root / name
        if path.suffix != ".ipynb":
            path = path.with_name(path.name + ".ipynb")
        if path.is_file() and path not in out:
            out.append(path)
    return out


def execution_order(notebooks: list[Path], root: Path, jobs: int) -> list[Path]:
    """The order in which the notebooks start: Sphinx's reading order (sorted paths relative
    to ``root``), except that the last ``jobs`` of them, the book's later and slowest chapters,
    start first, last one first.  Sphinx then reads the early notebooks as soon as they are
    done while the slow ones still run on the other cores, and the cores stay busy to the end;
    the notebooks still to read when the last one finishes are those slow ones (two at 2 jobs)."""
    ordered = sorted(notebooks, key=lambda p: Path(p).relative_to(root).as_posix())
    jobs = max(1, min(int(jobs), len(ordered)))
    if len(ordered) <= 1:
        return ordered
    return ordered[::-1][:jobs] + ordered[:len(ordered) - jobs]


def _mark(ready: Path | None, rel: str, suffix: str, text: str = "") -> None:
    """Mark one notebook (or the whole run, ``rel="DONE"``) for the book's ``await_notebooks``."""
    if ready is None:
        return
    path = ready / (rel if not suffix else f"{rel}.{suffix}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)                      # appears whole


NOTEBOOK_TIMEOUT = 1200
"""Seconds a notebook may run in all before it is stopped and fails (the longest chapter takes
about a minute on two cores); ``SHIPEKF_BOOK_TIMEOUT`` sets another."""
TIMEOUT_ENV = "SHIPEKF_BOOK_TIMEOUT"


def notebook_timeout() -> float:
    """The time limit of one notebook (s): ``SHIPEKF_BOOK_TIMEOUT``, else :data:`NOTEBOOK_TIMEOUT`;
    a one-line ValueError for a value that is not a number > 0."""
    text = os.environ.get(TIMEOUT_ENV, "").strip()
    if not text:
        return float(NOTEBOOK_TIMEOUT)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0.0 or value == float("inf"):
        raise ValueError(f"{TIMEOUT_ENV} = {text!r} must be a number of seconds > 0")
    return value


def _start_worker(env: dict) -> None:
    """A worker's start: its environment, which the kernels it starts inherit."""
    os.environ.update(env)


def _execute(path: str, timeout: int, allow_errors: bool, limit: float):
    """Execute one notebook (in a worker process) within ``limit`` seconds in all, each cell
    within ``timeout``: ``(path, notebook or None, seconds, error text)``."""
    import traceback

    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError, CellTimeoutError

    nb = nbformat.read(path, as_version=4)
    execution = nb.metadata.get("execution", {})    # as jupyter-cache: the notebook's own settings win
    client = NotebookClient(nb, timeout=execution.get("timeout", timeout),
                            allow_errors=execution.get("allow_errors", allow_errors),
                            record_timing=False, resources={"metadata": {"path": str(Path(path).parent)}})
    start = time.perf_counter()
    try:
        timed_out = asyncio.run(_within(client, limit))
    except (CellExecutionError, CellTimeoutError):
        return path, None, time.perf_counter() - start, traceback.format_exc()
    if timed_out:
        return (path, None, time.perf_counter() - start,
                f"notebook {Path(path).name} timed out: still running after {limit:g} s (the limit of one "
                f"notebook, {TIMEOUT_ENV}); its kernel was shut down")
    return path, nb, time.perf_counter() - start, None


async def _within(client, limit: float) -> bool:
    """Run ``client.async_execute()`` for at most ``limit`` seconds; True when it was stopped
    then (its run cancelled, and its kernel shut down whatever the cancelled run raised)."""
    task = asyncio.ensure_future(client.async_execute())
    done, _ = await asyncio.wait({task}, timeout=limit)
    if task in done:
        task.result()                           # a cell's error is raised here
        return False
    task.cancel()
    try:
        await task
    except BaseException:                       # noqa: BLE001 - the run was stopped; its kernel goes below
        pass
    km = client.km
    if km is not None and await km.is_alive():
        await km.shutdown_kernel(now=True)
    return True


BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread counts of the BLAS libraries, set to 1 in the kernels when notebooks run side by side."""


def worker_environment(at_once: int) -> dict:
    """What the executor's workers, and so the kernels they start, add to their environment:
    how many notebooks run at once (:data:`shipekf.book.notebook.PARALLEL_ENV`) and, when
    that is more than one, one BLAS thread per kernel (the notebooks already fill the cores;
    two BLAS threads per kernel on top made the wave sums' matrix products about 10 % slower).
    A variable the caller set itself is kept."""
    from shipekf.book.notebook import PARALLEL_ENV

    env = {PARALLEL_ENV: str(at_once)}
    if at_once > 1:
        env.update({k: os.environ.get(k, "1") for k in BLAS_THREAD_VARIABLES})
    return env


def execute_all(root: Path, cache_path: Path, jobs: int, timeout: int = 600, allow_errors: bool = False,
                log=print, ready: Path | None = None) -> list[str]:
    """Empty ``cache_path``, execute every toc notebook of ``root`` (``jobs`` at a time, in
    :func:`execution_order`) and cache the executed ones.  Returns the notebooks that failed
    (relative paths); each failure's traceback is logged.  ``ready``: a folder in which each
    notebook is marked once cached (``<path>.ok``) or failed (``<path>.failed``), and
    ``DONE`` is written when the run ends, however it ends."""
    try:
        return _execute_all(root, cache_path, jobs, timeout, allow_errors, log, ready)
    finally:
        _mark(ready, "DONE", "")


def _execute_all(root, cache_path, jobs, timeout, allow_errors, log, ready):
    from jupyter_cache import get_cache
    from jupyter_cache.base import CacheBundleIn

    if cache_path.exists():
        shutil.rmtree(cache_path)
    cache = get_cache(str(cache_path))
    notebooks = toc_notebooks(root)
    start = time.perf_counter()
    failed = []
    # the workers (and so the kernels they start) see how many notebooks run at once
    at_once = min(jobs, len(notebooks))
    limit = notebook_timeout()
    with ProcessPoolExecutor(max_workers=max(1, jobs), initializer=_start_worker,
                             initargs=(worker_environment(at_once),)) as pool:
        futures = {pool.submit(_execute, str(p), timeout, allow_errors, limit): p
                   for p in execution_order(notebooks, root, at_once)}
        for future in as_completed(futures):
            try:
                path, nb, seconds, error = future.result()
            except Exception as exc:               # the worker itself failed (not a cell)
                path, nb, seconds, error = str(futures[future]), None, 0.0, f"{type(exc).__name__}: {exc}"
            rel = Path(path).relative_to(root).as_posix()
            if error is not None:
                failed.append(rel)
                log(f"notebook {rel} FAILED after {seconds:.1f} s:\n{error}")
                _mark(ready, rel, "failed", error)
                continue
            cache.cache_notebook_bundle(CacheBundleIn(nb, str(Path(path).resolve()),
                                                      data={"execution_seconds": seconds}),
                                        check_validity=False, overwrite=True)
            _mark(ready, rel, "ok")
            log(f"executed {rel} in {seconds:.1f} s")
    log(f"{len(notebooks)} notebooks executed in {time.perf_counter() - start:.1f} s with {jobs} jobs"
        + (f"; {len(failed)} failed: {', '.join(sorted(failed))}" if failed else ""))
    return failed


def _config(root: Path) -> dict:
    import yaml

    return yaml.safe_load((root / "_config.yml").read_text(encoding="utf-8")) or {}


def derived_config(root: Path, cache_path: Path) -> dict:
    """``root/_config.yml`` with ``execute.execute_notebooks = "cache"`` and ``execute.cache =
    cache_path`` (absolute), and the local extensions' folders made absolute (jupyter-book
    reads them relative to the configuration file): what the build script builds with."""
    config = _config(root)
    sphinx = dict(config.get("sphinx") or {})
    if sphinx.get("local_extensions"):        # jupyter-book resolves these beside the config file
        sphinx["local_extensions"] = {name: str((Path(root) / path).resolve())
                                      for name, path in sphinx["local_extensions"].items()}
        config["sphinx"] = sphinx
    execute = dict(config.get("execute") or {})
    execute["execute_notebooks"] = "cache"
    execute["cache"] = str(Path(cache_path).resolve())
    config["execute"] = execute
    return config


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m shipekf.book.execute",
                                     description="Execute the book's notebooks in parallel into a fresh jupyter-cache.")
    parser.add_argument("cache", type=Path, help="the build's jupyter-cache folder (emptied first)")
    parser.add_argument("--root", type=Path, default=Path.cwd(), help="the book's root (default: here)")
    parser.add_argument("--jobs", type=int, default=None, help="notebooks at once (default: SHIPEKF_BOOK_JOBS or the cores)")
    parser.add_argument("--config", type=Path, default=None,
                        help="also write the build's configuration here (derived_config), after a success")
    parser.add_argument("--config-only", action="store_true",
                        help="only write --config, before any execution (the build then runs both side by side)")
    parser.add_argument("--ready", type=Path, default=None,
                        help="mark each notebook in this folder once cached (<path>.ok) or failed (<path>.failed), "
                             "and DONE at the end, for the book's await_notebooks extension")
    args = parser.parse_args(argv)
    jobs = args.jobs                  # checked first, also by --config-only: bad input stops the build early
    if jobs is None:
        env = os.environ.get("SHIPEKF_BOOK_JOBS", "")
        try:
            jobs = int(env) if env else (os.cpu_count() or 1)
        except ValueError:
            print(f"error: SHIPEKF_BOOK_JOBS = {env!r} must be a whole number >= 1", file=sys.stderr)
            return 2
    if jobs < 1:
        print(f"error: jobs = {jobs} must be at least 1", file=sys.stderr)
        return 2
    try:
        notebook_timeout()
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.config_only:
        if args.config is None:
            print("error: --config-only needs --config", file=sys.stderr)
            return 2
        _write_config(args.root, args.cache, args.config)
        return 0
    execute = _config(args.root).get("execute") or {}
    failed = execute_all(args.root.resolve(), args.cache.resolve(), jobs, int(execute.get("timeout", 600)),
                         bool(execute.get("allow_errors", False)), log=lambda s: print(s, flush=True),
                         ready=None if args.ready is None else args.ready.resolve())
    if failed:
        return 1
    if args.config is not None:
        _write_config(args.root, args.cache, args.config)
    return 0


def _write_config(root: Path, cache: Path, config: Path) -> None:
    import yaml

    from shipekf.core.files import atomic_path

    with atomic_path(config) as tmp:
        tmp.write_text(yaml.safe_dump(derived_config(root, cache), sort_keys=False), encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
