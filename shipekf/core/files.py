"""Atomic file output: write to a temporary name in the same folder, then rename."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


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


def write_csv(frame, path, float_format: str = "%.10g", chunk_rows: int = 65536) -> Path:
    """Write a pandas DataFrame as CSV, atomically, as ``frame.to_csv(path, index=False,
    float_format=float_format)`` does (the same text: floats through ``float_format``, NaN as
    an empty field, integers of any size as integers), except that booleans are written as
    1 and 0 (``to_csv`` writes True and False), but several times faster on long records: each block of rows is formatted by one ``%`` operation per row instead of one
    Python call per value (``tests/test_cli.py`` compares the two texts).

    Parameters
    ----------
    frame : pandas.DataFrame
        Columns of float, integer or boolean dtype (booleans are written as 0/1).
    path : path
    float_format : str
        ``%``-style format of the floats.
    chunk_rows : int
        Rows formatted and written at a time (memory, not the result).
    """
    import math

    import numpy as np

    cols = [str(c) for c in frame.columns]
    if any("," in c or '"' in c or "\n" in c for c in cols):
        raise ValueError(f"write_csv: column names must not need quoting, got {cols!r}")
    fmts, arrays = [], []
    for c in frame.columns:
        a = frame[c].to_numpy()
        if a.dtype.kind == "f":
            fmts.append(float_format)
            arrays.append(a.astype(float, copy=False))
        elif a.dtype.kind in "iub":
            fmts.append("%d")
            arrays.append(a)                   # tolist() gives Python ints (and bools), any size
        else:
            raise ValueError(f"write_csv: column {c!r} has dtype {a.dtype}; floats, integers or booleans only")
    row = ",".join(fmts)
    nan_text = float_format % math.nan
    empty = '""' if len(cols) == 1 else ""
    n = len(frame)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write((",".join(cols) + "\n").encode("ascii"))
            for i0 in range(0, n, chunk_rows):
                block = list(zip(*(a[i0:i0 + chunk_rows].tolist() for a in arrays)))
                text = "\n".join([row % r for r in block]) + "\n"
                if nan_text in text:     # pandas writes NaN as an empty field ('""' when it is the whole line)
                    text = ",".join(empty if f == nan_text else f for f in text.replace("\n", ",\n,").split(","))
                    text = text.replace(",\n,", "\n")
                fh.write(text.encode("ascii"))
    return Path(path)
