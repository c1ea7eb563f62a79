"""Sphinx extension: read each notebook only once this build's executor has cached it.

``scripts/build_book.sh`` starts ``python -m shipekf.book.execute`` and ``jupyter-book build``
at the same time, so that Sphinx reads the pages and the notebooks already executed while
the rest still run (its reading is one process; the notebooks fill the other cores).  The
script names, in ``SHIPEKF_BOOK_READY``, the folder where the executor marks each notebook
(``<path>.ok`` once it is in the build's emptied cache, ``<path>.failed`` when a cell
raised, ``DONE`` when it has finished), and in ``SHIPEKF_BOOK_EXECUTOR_PID`` its process.

Before a notebook's source is read (``source-read``, which comes before myst-nb looks it up
in the cache) this waits for its mark.  A failed notebook, one the executor finished without
caching, or an executor that is gone, stops the build with an error naming the notebook, so
myst-nb never executes a notebook itself and never serves one from an earlier build.
Without ``SHIPEKF_BOOK_READY`` (a ``jupyter-book build`` run by hand) it does nothing.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

from sphinx.errors import ExtensionError

READY_ENV = "SHIPEKF_BOOK_READY"
PID_ENV = "SHIPEKF_BOOK_EXECUTOR_PID"
POLL_S = 0.05


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # exists, owned by someone else
        return True
    return True


def wait_for(ready: Path, rel: str, pid: int | None, poll: float = POLL_S) -> None:
    """Return once ``ready/<rel>.ok`` exists; raise :class:`ExtensionError` when the
    notebook failed, the executor finished without it, or the executor process is gone."""
    ok, failed, done = ready / f"{rel}.ok", ready / f"{rel}.failed", ready / "DONE"
    while True:
        if ok.exists():
            return
        if failed.exists():
            raise ExtensionError(f"notebook {rel} failed to execute (its traceback is in the log above)")
        if done.exists():
            raise ExtensionError(f"notebook {rel} was not executed by this build's executor")
        if pid is not None and not _alive(pid):
            if ok.exists():
                return
            raise ExtensionError(f"the notebook executor (pid {pid}) stopped before notebook {rel} was executed")
        time.sleep(poll)


def _await(app, docname, source):
    ready = os.environ.get(READY_ENV)
    if not ready:
        return
    path = Path(app.env.doc2path(docname))
    if path.suffix != ".ipynb":
        return
    pid = os.environ.get(PID_ENV)
    wait_for(Path(ready), path.relative_to(app.srcdir).as_posix(), int(pid) if pid else None)


def setup(app):
    app.connect("source-read", _await, priority=100)   # before anything else reads the source
    return {"parallel_read_safe": True, "parallel_write_safe": True}
