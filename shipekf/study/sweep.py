r"""The Monte Carlo study over sea states and seeds (``shipekf sweep``).

For each Beaufort number :math:`n` the sea is ``base.at_beaufort(n)``'s
(:meth:`shipekf.Scenario.at_beaufort`: the wind of that Beaufort band in ``base``'s sea), the
same rule as the book's and the CLI's.  The filters keep ``base``'s settings in every sea (its
EKF, R included, and its complementary filter's tau): a filter on a ship is not told the sea
it is in (:mod:`shipekf.study.tuning`).  ``per_sea_r=True`` instead derives R again for each
sea, as if the filter knew it; that is an oracle, for contrast only.  Every seed is simulated
once and three estimators are scored on it:

``ekf``
    The batched EKF (:func:`shipekf.filters.batch.ekf_batch_metrics`: running sums only, nothing kept
    per step), with RMSE, the full-state NEES (dof 6), the roll/pitch NEES (dof 2) and the
    NIS (dof m), each averaged over the run's steps.
``cf``
    The complementary filter (:func:`shipekf.run_complementary`, one run at a time).
``accel``
    The EKF's own measurements (:func:`shipekf.filters.measurements.angle_measurements` with
    the scenario's EKF low-pass): low-passed accelerometer roll and pitch, gyro-integrated yaw.

:func:`run_sweep_tunings` gives several such tables (other EKF tunings, an oracle R) from one
set of simulated runs: each (sea, seed) is simulated once and every table's estimators are
scored on it.

The work is cut into chunks (one Beaufort number, up to ``chunk_size`` consecutive seeds);
a chunk holds only its own runs, and returns only its rows.  Chunks run in-process
(``workers=1``), in a local process pool, or on a Dask cluster; the chunking does not depend
on where they run, and each run's numbers depend only on its scenario and seed, so the table
is the same in every case.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np
import pandas as pd

from shipekf.filters.complementary import run_complementary
from shipekf.filters.config import EkfConfig
from shipekf.filters.measurements import angle_measurements
from shipekf.sea.beaufort import check_beaufort
from shipekf.study import metrics
from shipekf.study.scenario import Scenario
from shipekf.study.simulation import simulate

ESTIMATORS = ("ekf", "cf", "accel")
"""Estimator labels, in the order rows are sorted."""
COLUMNS = ("beaufort", "u10", "hs", "seed", "estimator", "rmse_roll_deg", "rmse_pitch_deg",
           "rmse_yaw_deg", "nees", "nees_att", "nis", "duration_s", "fs")
"""Columns of :func:`run_sweep`'s table."""
DEFAULT_CHUNK_SIZE = 32
"""Seeds per chunk, enough runs for the batched EKF to pay off, few enough to spread the work."""
DASK_CONNECT_TIMEOUT_S = 10.0
"""How long :func:`run_sweep` waits for a Dask scheduler before giving up."""


@dataclass(frozen=True)
class Chunk:
    """One unit of work: the runs ``seeds`` of ``scenario`` (a Beaufort ``beaufort`` sea)."""

    beaufort: int
    scenario: Scenario
    seeds: tuple
    estimators: tuple = ESTIMATORS
    extra: tuple = ()
    """More tables on the same runs (:func:`run_sweep_tunings`): ``(name, estimators,
    EkfConfig)`` each; their rows carry the name in a ``tuning`` column."""


def run_chunk(chunk: Chunk) -> pd.DataFrame:
    """Simulate the chunk's runs, score the estimators, return its rows (unsorted); with
    ``chunk.extra``, the rows of every table, told apart by a ``tuning`` column ("" for the
    chunk's own).

    Memory: the chunk's simulations and, per run, its estimates; nothing is kept per step
    once the chunk returns.
    """
    sc = chunk.scenario
    sims = [simulate(sc, s) for s in chunk.seeds]
    parts = [_score(chunk, sims, chunk.estimators, sc.ekf)]
    for name, estimators, cfg in chunk.extra:
        parts.append(_score(chunk, sims, estimators, cfg).assign(tuning=name))
    if not chunk.extra:
        return parts[0]
    parts[0] = parts[0].assign(tuning="")
    return pd.concat(parts, ignore_index=True)


def _score(chunk: Chunk, sims: list, estimators: tuple, ekf: EkfConfig) -> pd.DataFrame:
    """The rows of ``estimators`` on the chunk's simulated runs, the EKF (and the
    accelerometer baseline's low-pass) from ``ekf``."""
    from shipekf.filters.batch import ekf_batch_metrics

    sc = chunk.scenario
    imus = [x.imu for x in sims]
    truth = np.stack([x.euler for x in sims])                                   # (B, N, 3)
    common = {"beaufort": int(chunk.beaufort), "u10": float(sc.sea.u10), "hs": float(sc.sea.Hs),
              "duration_s": float(sc.duration), "fs": float(sc.fs)}
    rmse = {}
    nees = {}
    if "ekf" in estimators:
        bm = ekf_batch_metrics(imus, truth, np.stack([x.gyro_bias for x in sims]), ekf)
        rmse["ekf"] = np.degrees(bm.rmse)
        nees = {"nees": bm.nees, "nees_att": bm.nees_att, "nis": bm.nis}
    if "cf" in estimators:
        rmse["cf"] = np.degrees([metrics.rmse(run_complementary(x.imu, sc.cf).euler, x.euler) for x in sims])
    if "accel" in estimators:
        rows = []
        for x in sims:
            rows.append(metrics.rmse(angle_measurements(x.imu, ekf.lowpass_hz, ekf.lowpass_order), x.euler))
        rmse["accel"] = np.degrees(rows)
    out = []
    for name in estimators:
        for i, seed in enumerate(chunk.seeds):
            row = dict(common, seed=int(seed), estimator=name,
                       rmse_roll_deg=float(rmse[name][i, 0]), rmse_pitch_deg=float(rmse[name][i, 1]),
                       rmse_yaw_deg=float(rmse[name][i, 2]))
            for key in ("nees", "nees_att", "nis"):
                row[key] = float(nees[key][i]) if name == "ekf" else np.nan
            out.append(row)
    return pd.DataFrame(out, columns=list(COLUMNS))


def _int_arg(name: str, value, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{name} = {value!r} must be an integer >= {lo}")
    return int(value)


def _beauforts(beauforts) -> list[int]:
    if isinstance(beauforts, (int, np.integer, str)) and not isinstance(beauforts, bool):
        beauforts = [beauforts]
    try:
        values = list(beauforts)
    except TypeError:
        raise ValueError(f"beauforts = {beauforts!r} must be a Beaufort number 0-12 or a list of them") from None
    if not values:
        raise ValueError("beauforts is empty; give at least one Beaufort number 0-12")
    return list(dict.fromkeys(check_beaufort(n) for n in values))


def make_chunks(base: Scenario, beauforts: Iterable[int], n_seeds: int = 20, first_seed: int = 0,
                chunk_size: int = DEFAULT_CHUNK_SIZE, estimators: Sequence[str] = ESTIMATORS,
                ekf_config: Callable[[Scenario], EkfConfig] | None = None,
                per_sea_r: bool = False, extra: Sequence = ()) -> list[Chunk]:
    """The chunks of a sweep (arguments as in :func:`run_sweep`), in table order; ``extra``:
    ``(name, estimators, ekf_config, per_sea_r)`` of more tables on the same runs."""
    if not isinstance(base, Scenario):
        raise ValueError(f"base must be a shipekf.Scenario, got {type(base).__name__}")
    n_seeds = _int_arg("n_seeds", n_seeds, 1)
    first_seed = _int_arg("first_seed", first_seed, 0)
    chunk_size = _int_arg("chunk_size", chunk_size, 1)
    est = _estimators(estimators)
    configs = [(name, _estimators(e), _config_rule(base, fn, per)) for name, e, fn, per in extra]
    seeds = list(range(first_seed, first_seed + n_seeds))
    rule = _config_rule(base, ekf_config, per_sea_r)
    chunks = []
    for n in _beauforts(beauforts):
        sea = base.at_beaufort(n)                 # once per sea: it may derive R again
        sc = sea.replace(ekf=rule(sea))
        more = tuple((name, e, r(sea)) for name, e, r in configs)
        for i in range(0, n_seeds, chunk_size):
            chunks.append(Chunk(n, sc, tuple(seeds[i:i + chunk_size]), est, more))
    return chunks


def _estimators(estimators) -> tuple:
    est = tuple(estimators)
    bad = [e for e in est if e not in ESTIMATORS]
    if bad or not est:
        raise ValueError(f"estimators = {list(est)!r}; allowed: a non-empty subset of {', '.join(ESTIMATORS)}")
    return tuple(e for e in ESTIMATORS if e in est)


def _config_rule(base: Scenario, ekf_config, per_sea_r) -> Callable[[Scenario], EkfConfig]:
    """The EKF configuration of each sea's scenario: ``ekf_config(base)`` (or ``base.ekf``)
    in every sea, or with ``per_sea_r`` ``ekf_config`` of that sea's scenario (its R derived
    for that sea)."""
    if not isinstance(per_sea_r, (bool, np.bool_)):
        raise ValueError(f"per_sea_r = {per_sea_r!r} must be True or False")

    def config_for(sc):
        cfg = sc.ekf if ekf_config is None else ekf_config(sc)
        if not isinstance(cfg, EkfConfig):
            raise ValueError(f"ekf_config must return an EkfConfig, got {type(cfg).__name__}")
        return cfg

    if per_sea_r:
        return config_for
    design = config_for(base)
    return lambda sc: design


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    class _Bar(tqdm):
        monitor_interval = 0  # no monitor thread: it would keep the pool from forking
    return _Bar(total=total, desc="sweep", unit="chunk", file=sys.stderr, disable=not enabled,
                leave=False)


def _run_local(chunks, workers: int, bar) -> list[pd.DataFrame]:
    return map_local(run_chunk, chunks, workers, bar.update)


def map_local(fn, items, workers: int, done=None) -> list:
    """``[fn(x) for x in items]``, in ``workers`` processes when more than one (results in the
    order of ``items``); ``done(1)`` is called as each finishes.  ``fn`` must be importable."""
    done = done or (lambda k: None)
    if workers == 1:
        out = []
        for x in items:
            out.append(fn(x))
            done(1)
        return out
    import multiprocessing
    import threading
    from concurrent.futures import ProcessPoolExecutor, as_completed
    # "fork" is fastest and works from unguarded scripts, but forking a process that runs
    # other threads (a Jupyter kernel, a Dask client) can deadlock: then start the workers
    # from a clean process ("forkserver", else "spawn").
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        method = "fork"
    else:
        method = "forkserver" if "forkserver" in methods else "spawn"
    ctx = multiprocessing.get_context(method)
    items = list(items)
    results = [None] * len(items)
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = {pool.submit(fn, x): i for i, x in enumerate(items)}
        try:
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                done(1)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return results


def _run_dask(chunks, address: str, bar) -> list[pd.DataFrame]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError("dask_address needs Dask: pip install 'shipekf[dask]' "
                         "(dask and distributed)") from None
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise ValueError(f"cannot reach the Dask scheduler at {address!r}: {msg}") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=DASK_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError):
            raise ValueError(f"the Dask scheduler at {address!r} has no workers "
                             f"(waited {DASK_CONNECT_TIMEOUT_S:g} s)") from None
        futures = client.map(run_chunk, chunks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results = [None] * len(chunks)
        for fut in as_completed(futures, loop=client.loop):
            try:
                results[index[fut.key]] = fut.result()
            except ImportError as exc:
                raise ValueError(f"a Dask worker cannot import shipekf's dependencies: {exc}; "
                                 f"install shipekf on every worker") from None
            bar.update(1)
    return results


def run_sweep(base: Scenario, beauforts, n_seeds: int = 20, first_seed: int = 0,
              workers: int | None = None, dask_address: str | None = None, progress: bool = True,
              chunk_size: int = DEFAULT_CHUNK_SIZE, estimators: Sequence[str] = ESTIMATORS,
              ekf_config: Callable[[Scenario], EkfConfig] | None = None,
              per_sea_r: bool = False) -> pd.DataFrame:
    """Run the Monte Carlo study (module docstring) and return its tidy table.

    Parameters
    ----------
    base : Scenario
        Everything but the sea (ship, sensor, filters, fs, duration).
    beauforts : int or iterable of int
        Beaufort numbers 0-12 (duplicates are dropped).
    n_seeds : int
        Seeds per sea state, ``first_seed .. first_seed + n_seeds - 1``.
    first_seed : int
        >= 0.
    workers : int, optional
        Local worker processes (default ``os.cpu_count()``); 1 runs in this process.
        Ignored with ``dask_address``.
    dask_address : str, optional
        Address of a Dask scheduler (e.g. ``tcp://host:8786``): the chunks are mapped over
        its workers instead (needs the ``dask`` extra, and shipekf on the workers).
    progress : bool
        A tqdm bar over chunks on stderr.
    chunk_size : int
        Seeds per chunk (memory per worker grows with it; results do not depend on it beyond
        rounding of the batched EKF, which treats every run on its own).
    estimators : subset of ("ekf", "cf", "accel")
        Which estimators to score (default all).
    ekf_config : callable, optional
        ``ekf_config(scenario) -> EkfConfig``, to sweep a tuning other than ``base.ekf`` (e.g.
        :func:`shipekf.study.tuning.proposed_ekf_config`).  Called once with ``base``, and
        the result kept in every sea; with ``per_sea_r``, called with each sea's scenario.
    per_sea_r : bool
        False (default): every sea runs ``base``'s EKF settings, R included.  True: R is
        derived again for each sea (an R derived from ``base``; an R set by hand stays),
        and ``ekf_config`` is called per sea: the filter is told the sea, an oracle.

    Returns
    -------
    pandas.DataFrame
        One row per (beaufort, seed, estimator), sorted by Beaufort number, seed and
        estimator (``ekf``, ``cf``, ``accel``), with the columns of :data:`COLUMNS`:
        ``u10`` (m/s) and ``hs`` (m) of the sea, per-run RMSE in degrees, the EKF's
        step-averaged ``nees`` (dof 6), ``nees_att`` (dof 2) and ``nis`` (dof m; NaN for the
        other estimators), ``duration_s`` and ``fs`` (Hz).

    Raises
    ------
    ValueError
        Bad arguments; Dask not installed; scheduler unreachable.
    """
    chunks = make_chunks(base, beauforts, n_seeds, first_seed, chunk_size, estimators, ekf_config,
                         per_sea_r)
    return _sorted(pd.concat(_run_chunks(chunks, workers, dask_address, progress), ignore_index=True))


def run_sweep_tunings(base: Scenario, beauforts, tunings: dict, n_seeds: int = 20, first_seed: int = 0,
                      workers: int | None = None, dask_address: str | None = None, progress: bool = True,
                      chunk_size: int = DEFAULT_CHUNK_SIZE) -> dict:
    """Several :func:`run_sweep` tables on one set of simulated runs: each (sea, seed) is
    simulated once and every tuning's estimators are scored on it.

    Parameters
    ----------
    base, beauforts, n_seeds, first_seed, workers, dask_address, progress, chunk_size
        As in :func:`run_sweep`.
    tunings : mapping
        Table name -> a dict of :func:`run_sweep`'s ``estimators``, ``ekf_config`` and
        ``per_sea_r`` (each optional), in order; at least one.

    Returns
    -------
    dict
        Table name -> the table :func:`run_sweep` gives with those arguments, equal to it
        value for value (``tests/test_sweep.py``).
    """
    if not isinstance(tunings, dict) or not tunings:
        raise ValueError(f"tunings must be a non-empty dict of name -> run_sweep arguments, got {tunings!r}")
    allowed = {"estimators", "ekf_config", "per_sea_r"}
    specs = []
    for name, spec in tunings.items():
        if not isinstance(spec, dict) or set(spec) - allowed:
            raise ValueError(f"tunings[{name!r}] = {spec!r}: a dict with keys among {sorted(allowed)}")
        specs.append((str(name), spec.get("estimators", ESTIMATORS), spec.get("ekf_config"),
                      spec.get("per_sea_r", False)))
    if any(not name for name, *_ in specs):
        raise ValueError(f"tunings: every name must be a non-empty string, got {list(tunings)!r}")
    (first, est, fn, per), rest = specs[0], specs[1:]
    chunks = make_chunks(base, beauforts, n_seeds, first_seed, chunk_size, est, fn, per, extra=rest)
    table = pd.concat(_run_chunks(chunks, workers, dask_address, progress), ignore_index=True)
    if "tuning" not in table:                     # one tuning: the chunks' own rows only
        table = table.assign(tuning="")
    out = {}
    for key, name in [("", first)] + [(name, name) for name, *_ in rest]:
        out[name] = _sorted(table[table["tuning"] == key].drop(columns="tuning"))
    return out


def _run_chunks(chunks, workers, dask_address, progress) -> list:
    if dask_address is not None:
        if not isinstance(dask_address, str) or not dask_address.strip():
            raise ValueError(f"dask_address = {dask_address!r} must be a scheduler address such as tcp://host:8786")
    else:
        workers = (os.cpu_count() or 1) if workers is None else _int_arg("workers", workers, 1)
        workers = min(workers, len(chunks))
    with _progress(len(chunks), progress) as bar:
        if dask_address is not None:
            return _run_dask(chunks, dask_address.strip(), bar)
        return _run_local(chunks, workers, bar)


def _sorted(table: pd.DataFrame) -> pd.DataFrame:
    """Rows by Beaufort number, seed and estimator (the order of :data:`ESTIMATORS`)."""
    order = {e: i for i, e in enumerate(ESTIMATORS)}
    table = table.assign(_o=table["estimator"].map(order)).sort_values(
        ["beaufort", "seed", "_o"], kind="mergesort").drop(columns="_o").reset_index(drop=True)
    return table
