"""``python -m shipekf.warmup``: compile every numba kernel of the package into numba's cache.

The filters' kernels are compiled with ``cache=True``: the first call in a fresh install
compiles them (tens of seconds in all) and every later process loads them from the cache
(``__pycache__`` beside the sources).  ``make venv`` runs this once after installing, so that
neither the first ``make book`` (whose notebooks run several at once and would each compile
the same kernels) nor the first ``shipekf filter`` pays for compiling.  It runs each filter
on a short simulated hull record, through the same calls the book and the command line make;
the results are thrown away.  Safe to run again: loading from the cache is quick.

The kernels fall into two parts that share no compiled function (:data:`PARTS`): the MEKF's
modules (those of ``shipekf.filters.mekf``, ``mru``, which runs the MEKF, and ``peers``, whose smsfusion adapters
use its Euler covariance: Madgwick and Mahony) and the rest (the paper EKF's twin and batched engine, the
complementary filter).  With ``--jobs 2`` (the
default on a machine with two cores or more) the second part compiles in a child process
beside the first.  They must stay disjoint: numba's cache index is read, extended and
rewritten by each process that compiles a function, and two processes compiling different
signatures of one function can leave the index naming one signature's machine code for the
other's.  :func:`njit_modules`, :func:`driver_modules` and a test hold the parts to that.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import warnings

# part -> its modules; every module of the package that compiles a kernel is in exactly one part,
# and no module of one part imports a module of the other (tests/test_warmup.py)
PARTS = {
    "mekf": ("shipekf.filters.mekf.rotations", "shipekf.filters.mekf.model", "shipekf.filters.mekf.covariance",
             "shipekf.filters.mekf.level", "shipekf.filters.mekf.aiding", "shipekf.filters.mekf.manoeuvre",
             "shipekf.filters.mekf.kernel", "shipekf.filters.mru", "shipekf.filters.peers"),
    "ekf": ("shipekf.filters.batch_kernel", "shipekf.filters.batch_step", "shipekf.filters.complementary"),
}


def _record():
    """Two short simulated hull records (60 s, rigid-body specific force, lever arm, earth field)."""
    from shipekf.study.scenario import Scenario
    from shipekf.study.simulation import simulate

    sc = Scenario.paper().replace(**{"duration": 60.0, "ship.model": "rao", "sensor.accel_model": "rigid-body",
                                     "sensor.lever_arm": (5.0, 2.0, -10.0), "sensor.mag_model": "earth"})
    return sc, [simulate(sc, s) for s in (0, 1)]


def _warm_mekf(sc, sims) -> None:
    from shipekf.filters.mekf import MekfConfig, run_mekf
    from shipekf.filters.mru import MruConfig, run_mru

    imu = sims[0].imu
    for rec in (imu, imu.without_mag()):
        run_mekf(rec, MekfConfig(lever_arm=(5.0, 2.0, -10.0)))
    run_mru(imu.without_mag(), MruConfig(lever_arm=(5.0, 2.0, -10.0), point=(20.0, 0.0, 5.0), delay_s=20.0))
    from shipekf.filters.peers import run_madgwick, run_mahony

    run_madgwick(imu.without_mag(), engine="numba")
    run_mahony(imu.without_mag(), engine="numba")


def _warm_ekf(sc, sims) -> None:
    from shipekf.filters.batch import ekf_batch_metrics, run_ekf_batch
    from shipekf.filters.complementary import run_complementary
    from shipekf.filters.ekf import run_ekf
    from shipekf.filters.kinematics import paper_jacobian

    imus = [s.imu for s in sims]
    run_ekf(imus[0], sc.ekf, engine="compiled")
    run_ekf_batch(imus, sc.ekf, store="std", jacobian=paper_jacobian)
    ekf_batch_metrics(imus, [s.euler for s in sims], [s.gyro_bias for s in sims], sc.ekf)
    run_complementary(imus[0], sc.cf)


_WARMERS = {"mekf": _warm_mekf, "ekf": _warm_ekf}


def warm_up(parts=tuple(PARTS)) -> float:
    """Run the compiled filters of ``parts`` (names of :data:`PARTS`) once each on a short
    record, in this process; returns the seconds it took."""
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise ValueError(f"unknown warm-up part(s) {unknown}; allowed: {sorted(PARTS)}")
    start = time.perf_counter()
    sc, sims = _record()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for part in parts:
            _WARMERS[part](sc, sims)
    return time.perf_counter() - start


def njit_modules() -> set[str]:
    """The modules of the package that compile numba kernels: those that import the package's
    ``njit`` (:mod:`shipekf.core.jit`) or numba itself, but for :mod:`shipekf.core.jit`, which
    defines it."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parent
    out = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            if any(n == "numba" or n.startswith("numba.") or n == "shipekf.core.jit" for n in names):
                parts = path.relative_to(root).with_suffix("").parts
                out.add(".".join(("shipekf",) + (parts[:-1] if parts[-1] == "__init__" else parts)))
                break
    return out - {"shipekf.core.jit"}


def driver_modules(function) -> set[str]:
    """The package's modules that a warm-up function (``_record``, ``_warm_mekf``,
    ``_warm_ekf``) imports in its body."""
    import ast
    import inspect
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    return {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("shipekf")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m shipekf.warmup", description=__doc__.split("\n\n")[0])
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes compiling at once, 1 or 2 (default: 2 when the machine has two cores)")
    p.add_argument("--part", choices=sorted(PARTS), default=None, help="only this part's kernels")
    args = p.parse_args(argv)
    if args.jobs not in (1, 2):
        p.error(f"--jobs {args.jobs}: allowed 1 or 2")
    if args.part is not None:
        parts = (args.part,)
    elif args.jobs == 2:
        start = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-m", "shipekf.warmup", "--part", "ekf"])
        try:
            warm_up(("mekf",))
        finally:
            status = child.wait()
        seconds = time.perf_counter() - start
        if status:
            print(f"shipekf: the warm-up of part 'ekf' failed (exit {status})", file=sys.stderr)
            return 1
        print(f"shipekf: numba kernels compiled or loaded from the cache in {seconds:.1f} s "
              "(two processes)")
        return 0
    else:
        parts = tuple(PARTS)
    seconds = warm_up(parts)
    print(f"shipekf: numba kernels of {', '.join(parts)} compiled or loaded from the cache in {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
