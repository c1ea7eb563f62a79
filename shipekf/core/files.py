"""Atomic file output: write to a temporary name in the same folder, then rename; and reading a
whole input file with a one-line error."""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path


def read_bytes(path) -> tuple[bytes, str]:
    """The bytes of the file ``path`` and its name for messages, or a one-line ``ValueError``
    saying why it cannot be read."""
    where = str(Path(path))
    try:
        return Path(path).read_bytes(), where
    except OSError as exc:
        raise ValueError(f"cannot read {where!r}: {exc.strerror or exc}") from None


def check_output(path) -> Path:
    """``path`` as a Path, or a one-line ``ValueError`` when its folder is missing or it is a folder."""
    path = Path(path)
    if not path.parent.is_dir():
        raise ValueError(f"output folder {str(path.parent)!r} does not exist")
    if path.is_dir():
        raise ValueError(f"output {str(path)!r} is a folder; give a file name")
    return path


@contextlib.contextmanager
def atomic_path(path, suffix: str = ""):
    """Yield a temporary path beside ``path``; rename it to ``path`` only on success.

    Nothing half-written is ever left at ``path``: on any exception the temporary file is
    removed and ``path`` keeps its previous content (or stays absent).
    """
    path = check_output(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix or path.suffix)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def _csv_block(job: tuple, i0: int) -> bytes:
    """Rows ``i0 .. i0 + chunk_rows`` of a `write_csv` job, as text."""
    arrays, row, nan_text, empty, chunk_rows = job
    cols = [a[i0:i0 + chunk_rows].tolist() for a in arrays]
    flat = [None] * (len(cols[0]) * len(cols))      # the block's values row by row, as Python
    for j, c in enumerate(cols):                    # numbers (ints stay ints, of any size)
        flat[j::len(cols)] = c
    text = ((row + "\n") * len(cols[0])) % tuple(flat)   # one % for the block: 15 % faster than one per row
    if nan_text in text:     # pandas writes NaN as an empty field ('""' when it is the whole line)
        text = ",".join(empty if f == nan_text else f for f in text.replace("\n", ",\n,").split(","))
        text = text.replace(",\n,", "\n")
    return text.encode("ascii")


_WORKER_JOB: tuple = ()
"""In a forked `write_csv` worker only: the job it formats blocks of (set by its initializer)."""


def _set_worker_job(job: tuple) -> None:
    global _WORKER_JOB
    _WORKER_JOB = job


def _worker_block(i0: int) -> bytes:
    return _csv_block(_WORKER_JOB, i0)


def _can_fork_workers() -> bool:
    """Forked worker processes are used on Linux only (macOS's fork is unsafe with its system
    libraries, Windows has none), and never from a daemonic process (which may not have
    children: a ``multiprocessing`` pool's or a Dask nanny's worker)."""
    import multiprocessing

    return sys.platform.startswith("linux") and not multiprocessing.current_process().daemon


def write_csv(frame, path, float_format: str = "%.10g", chunk_rows: int = 8192,
              workers: int | None = None) -> Path:
    """Write a pandas DataFrame (or a mapping of column names to arrays) as CSV, atomically, as
    ``frame.to_csv(path, index=False, float_format=float_format)`` does (the same text: floats
    through ``float_format``, NaN as an empty field, integers of any size as integers), except
    that booleans are written as 1 and 0 (``to_csv`` writes True and False), but several times
    faster on long records: each block of rows is formatted by one ``%`` operation
    instead of one Python call per value, and blocks are formatted by ``workers`` processes
    side by side (``tests/test_cli.py`` compares the texts).

    Parameters
    ----------
    frame : pandas.DataFrame or mapping
        Columns of float, integer or boolean dtype (booleans are written as 0/1); a mapping
        gives each column's name and its 1-D array, all of one length.
    path : path
    float_format : str
        ``%``-style format of the floats.
    chunk_rows : int
        Rows formatted and written at a time (memory, not the result).
    workers : int, optional
        Processes that format blocks (forked, on Linux only and never from a daemonic
        process; elsewhere 1; the text does not depend on it).  Default: up to 2 (the CPUs
        this process may use) when there are more than two blocks, else 1.
    """
    import math

    import numpy as np

    if hasattr(frame, "columns"):
        frame = {c: frame[c].to_numpy() for c in frame.columns}
    cols = [str(c) for c in frame]
    if any("," in c or '"' in c or "\n" in c for c in cols):
        raise ValueError(f"write_csv: column names must not need quoting, got {cols!r}")
    fmts, arrays = [], []
    for c, a in frame.items():
        a = np.asarray(a)
        if a.ndim != 1 or a.shape != np.shape(next(iter(frame.values()))):
            raise ValueError(f"write_csv: column {c!r} has shape {a.shape}; every column must be 1-D, of one length")
        if a.dtype.kind == "f":
            fmts.append(float_format)
            arrays.append(a.astype(float, copy=False))
        elif a.dtype.kind in "iub":
            fmts.append("%d")
            arrays.append(a)                   # tolist() gives Python ints (and bools), any size
        else:
            raise ValueError(f"write_csv: column {c!r} has dtype {a.dtype}; floats, integers or booleans only")
    n = len(arrays[0]) if arrays else 0
    starts = range(0, n, chunk_rows)
    if workers is None:
        workers = min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
        workers = workers if len(starts) > 2 else 1
    if workers > 1 and not _can_fork_workers():
        workers = 1
    job = (arrays, ",".join(fmts), float_format % math.nan, '""' if len(cols) == 1 else "", chunk_rows)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write((",".join(cols) + "\n").encode("ascii"))
            if workers > 1:
                import multiprocessing
                from concurrent.futures import ProcessPoolExecutor

                # forked, so the arrays reach the workers without pickling; a worker that dies
                # raises BrokenProcessPool here (and the temporary file is removed)
                with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                         initializer=_set_worker_job, initargs=(job,)) as pool:
                    for text in pool.map(_worker_block, starts):           # in order
                        fh.write(text)
            else:
                for i0 in starts:
                    fh.write(_csv_block(job, i0))
    return Path(path)
