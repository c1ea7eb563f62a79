"""Open any recorded log the package reads, by its extension and content."""
from __future__ import annotations

from pathlib import Path

from shipekf.logs.broad import read_broad
from shipekf.logs.xsens import read_xsens
from shipekf.sensors.imu_data import ImuData

__all__ = ["read_log"]


def read_log(log) -> tuple[ImuData, str]:
    """Read ``log`` by extension and content.

    Parameters
    ----------
    log : str or path
        A BROAD trial (``.mat`` or the book's ``.npz``) or an Xsens MT Manager text export.

    Returns
    -------
    imu : ImuData
    kind : {"broad", "xsens"}

    Raises
    ------
    ValueError
        For a missing or unreadable file, an HDF5 file, or a malformed log.
    """
    path = Path(log)
    if not path.is_file():
        raise ValueError(f"log {str(path)!r} does not exist or is not a file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    suffix = path.suffix.lower()
    if suffix in (".mat", ".npz") or head.startswith((b"MATLAB", b"PK")):
        return read_broad(path).imu, "broad"
    if suffix in (".hdf5", ".h5"):
        raise ValueError(f"{str(path)!r}: HDF5 is not read; use the trial's .mat file "
                         "(BROAD ships both with the same data)")
    return read_xsens(path), "xsens"
