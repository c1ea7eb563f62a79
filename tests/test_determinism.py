"""Same inputs, same numbers: the book's glued values and the simulation are reproducible.

* Every notebook that glues values is executed a second time (nbclient, the same kernel and
  environment as the book build: MPLBACKEND=Agg, PYTHONHASHSEED=0, cwd = the notebook's
  folder, no SHIPEKF_* overrides) into tmp_path; its glue must equal, key for key and
  character for character, the ``*.glue.json`` that MyST-NB wrote for the session's build.
  Two notebooks run at a time (2 cores).
* ``simulate(scenario, seed)`` in fresh interpreters with different PYTHONHASHSEEDs gives
  bit-identical arrays, equal to this process's.
"""
from __future__ import annotations

import concurrent.futures
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import build_env, source_digest

_EXECUTE = r"""
import sys, nbformat
from nbclient import NotebookClient
src, dst, cwd = sys.argv[1:4]
nb = nbformat.read(src, as_version=4)
NotebookClient(nb, timeout=600, kernel_name="python3", allow_errors=False,
               resources={"metadata": {"path": cwd}}).execute()
nbformat.write(nb, dst)
"""


def _execute(src: Path, dst: Path, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _EXECUTE, str(src), str(dst), str(src.parent)],
                          env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          stdin=subprocess.DEVNULL, timeout=1200)


def _glue_of(path: Path) -> dict:
    """``{key: mime bundle}`` of an executed notebook, extracted as MyST-NB does."""
    import nbformat
    from myst_nb.ext.glue import extract_glue_data_cell

    nb = nbformat.read(path, as_version=4)
    out = {}
    for cell in nb.cells:
        if cell.cell_type == "code":
            for key, output in extract_glue_data_cell(cell):
                out[key] = dict(output["data"])
    return out


@pytest.fixture(scope="module")
def reexecuted(book_build, tmp_path_factory) -> dict:
    """``{docname: glue}`` of a second execution of every notebook that glues values."""
    first = book_build.glue()
    assert first, f"no *.glue.json under {book_build.jupyter_execute}"
    _skip_if_sources_changed(book_build, "before the second execution")
    out_dir = tmp_path_factory.mktemp("second-execution")
    env = build_env(book_build.root)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    jobs = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        for docname in sorted(first, reverse=True):  # the later chapters are the slow ones
            src = book_build.root / f"{docname}.ipynb"
            assert src.is_file(), f"{src}: source of {docname}.glue.json not found"
            dst = out_dir / f"{docname.replace('/', '__')}.ipynb"
            jobs[docname] = (pool.submit(_execute, src, dst, env), dst)
        results = {}
        for docname, (job, dst) in jobs.items():
            proc = job.result()
            tail = "\n".join(proc.stdout.splitlines()[-30:])
            assert proc.returncode == 0, f"second execution of {docname} failed:\n{tail}"
            results[docname] = _glue_of(dst)
    _skip_if_sources_changed(book_build, "during the second execution")
    return results


def _skip_if_sources_changed(book_build, when: str) -> None:
    """The comparison means nothing if the package or a notebook was edited meanwhile (in a
    shared work tree; never in CI's fresh clone)."""
    if book_build.sources and source_digest(book_build.root) != book_build.sources:
        pytest.skip(f"sources changed between the book build and {when}: not comparable")


@pytest.mark.book
def test_glued_values_are_identical_in_a_second_execution(book_build, reexecuted):
    first = book_build.glue()
    assert sorted(reexecuted) == sorted(first)
    differences = []
    for docname, glue in sorted(first.items()):
        again = reexecuted[docname]
        for key in sorted(set(glue) | set(again)):
            a, b = glue.get(key), again.get(key)
            if a != b:
                differences.append(f"{docname}: {key}: build {a!r} != second execution {b!r}")
    n_keys = sum(len(g) for g in first.values())
    assert not differences, (f"{len(differences)} of {n_keys} glued values differ:\n"
                             + "\n".join(differences[:50]))
    assert n_keys > 100


# ------------------------------------------------------------------------- simulate
_DIGESTS = r"""
import hashlib, json, sys
import numpy as np
from shipekf import Scenario
from shipekf import simulate

def digest(sim):
    h = hashlib.sha256()
    for name in ("t", "eta", "euler", "euler_rate", "omega", "position", "force", "gyro_bias", "accel_bias"):
        a = np.ascontiguousarray(getattr(sim, name))
        h.update(f"{name}{a.dtype}{a.shape}".encode()); h.update(a.tobytes())
    for name in ("t", "gyro", "accel"):
        a = np.ascontiguousarray(getattr(sim.imu, name))
        h.update(f"imu.{name}{a.dtype}{a.shape}".encode()); h.update(a.tobytes())
    return h.hexdigest()

CASES = {
    "paper-seed-3": (Scenario.paper(), 3),
    "beaufort-9-seed-0": (Scenario.paper().at_beaufort(9).replace(duration=120.0), 0),
    "rao-speed-rigid-body": (Scenario.paper().replace(**{"ship.model": "rao", "ship.speed": 6.0,
        "sensor.accel_model": "rigid-body", "sensor.lever_arm": (10.0, -2.0, 15.0), "duration": 60.0}), 11),
}

def digests():
    return {k: digest(simulate(sc, seed)) for k, (sc, seed) in CASES.items()}
"""


def _digests(hashseed: str, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SHIPEKF_")}
    env["PYTHONHASHSEED"] = hashseed
    env.update(extra)
    script = _DIGESTS + "\nprint(json.dumps(digests()))\n"
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_simulate_is_bit_identical_across_processes():
    a, b = _digests("1"), _digests("4242")
    assert a == b
    namespace: dict = {}
    exec(_DIGESTS, namespace)  # and in this process, after everything the session ran
    assert namespace["digests"]() == a
    assert len(set(a.values())) == len(a)  # the cases differ from each other
    assert all(len(v) == len(hashlib.sha256().hexdigest()) for v in a.values())


def test_simulate_does_not_depend_on_the_number_of_blas_threads():
    """The direct wave sum (ship speed > 0) is a matrix product, which a threaded BLAS splits
    by thread; the book runs its kernels with one BLAS thread each, a user's Python with all
    the cores: the same bits either way."""
    one = _digests("0", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    two = _digests("0", OPENBLAS_NUM_THREADS="2", OMP_NUM_THREADS="2")
    assert one == two
