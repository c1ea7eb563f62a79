"""Execute every notebook of the book at once, on all cores, into the build's jupyter-cache.

``scripts/build_book.sh`` runs ``python -m shipekf.book.execute CACHE --config CONFIG`` in the
book's root before ``jupyter-book build``.  It empties ``CACHE`` (the build's own
``<BUILD_DIR>/.jupyter_cache``), executes each notebook named in ``_toc.yml`` from scratch in
its own kernel, several at a time (:func:`execute_all`), stores each executed notebook in the
cache, and writes ``CONFIG``: ``_config.yml`` with ``execute_notebooks: cache`` and that
cache (:func:`derived_config`).  The build script builds with ``--config CONFIG``, so myst-nb
takes each notebook's outputs from the cache, and deletes the cache when it exits.  Every
build still executes every notebook from scratch: the cache is emptied first and holds only
this build's executions, so nothing stale is ever served and an edit to the package is
always seen.  ``_config.yml`` itself keeps ``execute_notebooks: force``: a ``jupyter-book
build`` run by hand executes every notebook itself and reads no cache.

Failure rules are those of the build: a cell that raises fails this step, which prints the
notebook's traceback and exits 1 (and the build script then fails); a notebook that is not
in the cache (for example one added to the toc while this ran) would be executed by myst-nb
itself, which raises on a cell error too (``nb_execution_raise_on_error``).  The same
executor as myst-nb's cache mode runs each notebook
(``jupyter_cache.executors.utils.single_nb_execution``: the notebook's folder as working
directory, the configuration's timeout, errors not allowed).

Jobs: ``--jobs``, else the ``SHIPEKF_BOOK_JOBS`` environment variable, else the number of
cores.  The later chapters are the slow ones, so notebooks start in reverse toc order.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

__all__ = ["toc_notebooks", "execute_all", "derived_config", "main"]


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


def _execute(path: str, timeout: int, allow_errors: bool):
    """Execute one notebook (in a worker process): ``(path, notebook or None, seconds, error text)``."""
    import nbformat
    from jupyter_cache.executors.utils import single_nb_execution

    nb = nbformat.read(path, as_version=4)
    result = single_nb_execution(nb, cwd=str(Path(path).parent), timeout=timeout, allow_errors=allow_errors,
                                 meta_override=True)
    if result.err is not None:
        return path, None, result.time, result.exc_string or repr(result.err)
    return path, nb, result.time, None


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
                log=print) -> list[str]:
    """Empty ``cache_path``, execute every toc notebook of ``root`` (``jobs`` at a time) and
    cache the executed ones.  Returns the notebooks that failed (relative paths); each
    failure's traceback is logged."""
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
    with ProcessPoolExecutor(max_workers=max(1, jobs), initializer=os.environ.update,
                             initargs=(worker_environment(at_once),)) as pool:
        futures = {pool.submit(_execute, str(p), timeout, allow_errors): p for p in reversed(notebooks)}
        for future in as_completed(futures):
            try:
                path, nb, seconds, error = future.result()
            except Exception as exc:               # the worker itself failed (not a cell)
                path, nb, seconds, error = str(futures[future]), None, 0.0, f"{type(exc).__name__}: {exc}"
            rel = Path(path).relative_to(root).as_posix()
            if error is not None:
                failed.append(rel)
                log(f"notebook {rel} FAILED after {seconds:.1f} s:\n{error}")
                continue
            cache.cache_notebook_bundle(CacheBundleIn(nb, str(Path(path).resolve()),
                                                      data={"execution_seconds": seconds}),
                                        check_validity=False, overwrite=True)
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
    args = parser.parse_args(argv)
    jobs = args.jobs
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
    execute = _config(args.root).get("execute") or {}
    failed = execute_all(args.root.resolve(), args.cache.resolve(), jobs, int(execute.get("timeout", 600)),
                         bool(execute.get("allow_errors", False)), log=lambda s: print(s, flush=True))
    if failed:
        return 1
    if args.config is not None:
        import yaml

        from shipekf.core.files import atomic_path

        with atomic_path(args.config) as tmp:
            tmp.write_text(yaml.safe_dump(derived_config(args.root, args.cache), sort_keys=False), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
