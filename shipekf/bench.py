"""``python -m shipekf.bench`` (``make bench``): how fast the estimators are, measured side by side.

Everything printed comes from this one run on this machine; ratios are between numbers measured
here, one after the other, so they say more than the absolute figures.  Nothing is asserted.

* Throughput of the EKF in filter-steps per second (one step = one predict + update of one run):
  the filterpy loop (:func:`shipekf.run_ekf`, a few runs one after the other) against the
  batched filter (:func:`shipekf.filters.batch.ekf_batch_metrics` and
  :func:`shipekf.filters.batch.run_ekf_batch` on B runs at once), their ratio and the cost per
  filter-step in microseconds.
* The same two throughputs for the whole machine: two processes at once, each with its own
  runs, as ``shipekf sweep`` uses the cores.
* The cost of one run of each estimator relative to simulating that run.
* The default book's build time (``scripts/build_book.sh`` into a temporary ``BUILD_DIR``),
  unless ``--no-book``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from shipekf.study.simulation import simulate_batch

REPO = Path(__file__).resolve().parent.parent


def _best(fn, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls of ``fn`` (s)."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def throughput(n_loop: int, batch: int, duration: float, repeat: int = 1) -> dict:
    """Filter-steps per second of the filterpy loop and of the batched EKF.

    ``n_loop`` runs through :func:`run_ekf`, ``batch`` runs through the batched functions,
    every run ``duration`` s of the paper scenario; each timed ``repeat`` times, interleaved,
    keeping the fastest.  The batched times include stacking the inputs and the
    measurements, as the loop's include its own.
    """
    from shipekf.filters.batch import ekf_batch_metrics, run_ekf_batch
    from shipekf.filters.ekf import run_ekf
    from shipekf.study.scenario import Scenario

    sc = Scenario.paper().replace(duration=duration)
    steps = sc.n_samples - 1
    loop_imus, _, _ = simulate_batch(sc, range(n_loop))
    imus, te, tb = simulate_batch(sc, range(10_000, 10_000 + batch))
    # interleaved, so that a slow spell of this shared machine hits all three alike
    best = {"loop": np.inf, "metrics": np.inf, "batch": np.inf}
    for _ in range(repeat):
        for key, fn in (("loop", lambda: [run_ekf(i, sc.ekf) for i in loop_imus]),
                        ("metrics", lambda: ekf_batch_metrics(imus, te, tb, sc.ekf)),
                        ("batch", lambda: run_ekf_batch(imus, sc.ekf, store="none"))):
            best[key] = min(best[key], _best(fn, 1))
    t_loop, t_metrics, t_batch = best["loop"], best["metrics"], best["batch"]
    return {"steps": steps, "n_loop": n_loop, "batch": batch, "duration": duration,
            "loop": n_loop * steps / t_loop, "metrics": batch * steps / t_metrics,
            "batch_none": batch * steps / t_batch}


def _timed_worker(kind: str, seeds, duration: float, repeat: int, barrier, results) -> None:
    """Simulate ``seeds``, warm up on two of them, then ``repeat`` times: wait for the other
    workers and time one pass of ``kind`` over all the runs."""
    try:
        _time_passes(kind, seeds, duration, repeat, barrier, results)
    except BaseException as exc:   # tell the parent, and free the other workers
        barrier.abort()
        results.put(f"{type(exc).__name__}: {exc}")


def _time_passes(kind, seeds, duration, repeat, barrier, results) -> None:
    from shipekf.filters.batch import run_ekf_batch
    from shipekf.filters.ekf import run_ekf
    from shipekf.study.scenario import Scenario

    sc = Scenario.paper().replace(duration=duration)
    imus, _, _ = simulate_batch(sc, seeds)
    if kind == "batch":
        fn = lambda runs: run_ekf_batch(runs, sc.ekf, store="none")  # noqa: E731
    else:
        fn = lambda runs: [run_ekf(i, sc.ekf) for i in runs]  # noqa: E731
    fn(imus[:2])
    times = []
    for _ in range(repeat):
        barrier.wait()
        t = time.perf_counter()
        fn(imus)
        times.append(time.perf_counter() - t)
    results.put(times)


def two_processes(n_loop: int, batch: int, duration: float, workers: int = 2, repeat: int = 1) -> dict:
    """Filter-steps per second of the whole machine with ``workers`` processes at once.

    Each process runs its own ``n_loop`` filterpy runs, or its own ``batch`` runs through
    :func:`run_ekf_batch`, started together (a barrier); the rate is all their steps over
    the slowest one's time, best of ``repeat`` passes.  This is how
    :func:`shipekf.study.sweep.run_sweep` uses the cores.
    """
    import multiprocessing

    from shipekf.study.scenario import Scenario

    steps = Scenario.paper().replace(duration=duration).n_samples - 1
    ctx = multiprocessing.get_context("spawn")
    out = {}
    for kind, per in (("loop", n_loop), ("batch", batch)):
        barrier, results = ctx.Barrier(workers), ctx.Queue()
        procs = [ctx.Process(target=_timed_worker, args=(kind, range(20_000 + w * per, 20_000 + (w + 1) * per),
                                                          duration, repeat, barrier, results))
                 for w in range(workers)]
        for pr in procs:
            pr.start()
        got = [results.get(timeout=1800) for _ in procs]
        for pr in procs:
            pr.join()
        failed = [g for g in got if isinstance(g, str)]
        if failed:
            raise RuntimeError(f"bench worker failed: {failed[0]}")
        times = np.array(got)   # (workers, repeat)
        out[kind] = workers * per * steps / times.max(axis=0).min()
    return out


def single_run(duration: float, repeat: int = 3) -> dict:
    """Wall time (s) of one run of each estimator and of the simulation, paper scenario."""
    from shipekf.filters.batch import run_ekf_batch
    from shipekf.filters.complementary import run_complementary
    from shipekf.filters.ekf import run_ekf
    from shipekf.filters.measurements import angle_measurements
    from shipekf.filters.mekf import run_mekf
    from shipekf.filters.peers import run_vqf
    from shipekf.study.scenario import Scenario
    from shipekf.study.simulation import simulate

    sc = Scenario.paper().replace(duration=duration)
    imu = simulate(sc, 0).imu
    lp = sc.ekf
    run_mekf(imu.slice(0, 10))   # compile (or load the cache) outside the timing

    return {"simulate": _best(lambda: simulate(sc, 1), repeat),
            "EKF (filterpy loop)": _best(lambda: run_ekf(imu, sc.ekf), repeat),
            "complementary filter": _best(lambda: run_complementary(imu, sc.cf), repeat),
            "accelerometer angles": _best(lambda: angle_measurements(imu, lp.lowpass_hz, lp.lowpass_order), repeat),
            "batched EKF, B = 1": _best(lambda: run_ekf_batch([imu], sc.ekf, store="full"), repeat),
            "MEKF (numba, compiled)": _best(lambda: run_mekf(imu), repeat),
            "VQF (C++)": _best(lambda: run_vqf(imu), repeat)}


def book_build_time(venv: str | None = None) -> tuple[float, int]:
    """Seconds and exit status of ``scripts/build_book.sh`` into a temporary BUILD_DIR."""
    venv = venv or os.environ.get("VENV") or str(Path(sys.prefix))
    with tempfile.TemporaryDirectory(prefix="shipekf-bench-") as tmp:
        env = dict(os.environ, VENV=venv, BUILD_DIR=str(Path(tmp) / "_build"), SCENARIO="", BEAUFORT="")
        env.setdefault("MPLBACKEND", "Agg")
        t = time.perf_counter()
        proc = subprocess.run(["bash", str(REPO / "scripts" / "build_book.sh")], cwd=REPO, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        elapsed = time.perf_counter() - t
    if proc.returncode != 0:
        tail = [ln for ln in proc.stderr.splitlines() if ln.strip()][-1:] or [""]
        print(f"  (book build failed, exit {proc.returncode}: {tail[0][:200]})")
    return elapsed, proc.returncode


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m shipekf.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small sizes (for tests): B = 64 runs of 10 s")
    p.add_argument("--no-book", action="store_true", help="skip the book build")
    p.add_argument("--batch", type=int, default=None, metavar="B", help="runs in the batched EKF (default 2000)")
    args = p.parse_args(argv)
    if args.quick:
        n_loop, batch, duration, single_dur, repeat = 2, 64, 10.0, 30.0, 1
    else:
        n_loop, batch, duration, single_dur, repeat = 3, 2000, 30.0, 90.0, 3
    if args.batch is not None:
        if args.batch < 1:
            p.error("--batch must be >= 1")
        batch = args.batch

    print("shipekf bench: all numbers from this run; ratios compare numbers measured side by side")
    print(f"machine: {os.cpu_count()} cores; numpy {np.__version__}; python {sys.version.split()[0]}")
    tp = throughput(n_loop, batch, duration, repeat)
    print(f"\nEKF throughput (paper scenario, {tp['duration']:g} s runs = {tp['steps']} filter-steps each)")
    rows = [(f"filterpy loop, run_ekf, {tp['n_loop']} runs", tp["loop"]),
            (f"batched, ekf_batch_metrics, B = {tp['batch']}", tp["metrics"]),
            (f"batched, run_ekf_batch(store='none'), B = {tp['batch']}", tp["batch_none"])]
    for label, rate in rows:
        print(f"  {label:<52s} {rate:>12,.0f} filter-steps/s  {1e6 / rate:>9.2f} us/filter-step")
    print(f"ratio batched / filterpy: {tp['metrics'] / tp['loop']:.1f}x (ekf_batch_metrics), "
          f"{tp['batch_none'] / tp['loop']:.1f}x (run_ekf_batch)")

    workers = 2
    par = two_processes(n_loop, batch, duration, workers, repeat)
    print(f"\nThe whole machine: {workers} processes at once (as shipekf sweep's local pool), each "
          f"with its own runs")
    for label, rate in ((f"filterpy loop, {n_loop} runs per process", par["loop"]),
                        (f"batched run_ekf_batch, B = {batch} per process", par["batch"])):
        print(f"  {label:<52s} {rate:>12,.0f} filter-steps/s  {1e6 / rate:>9.2f} us/filter-step")
    print(f"ratio batched / filterpy, {workers} processes each: {par['batch'] / par['loop']:.1f}x; "
          f"batched, {workers} processes / 1: {par['batch'] / tp['batch_none']:.2f}x")

    sr = single_run(single_dur, repeat=3)
    base = sr["simulate"]
    print(f"\nOne run ({single_dur:g} s at 50 Hz), wall time relative to simulating it")
    for label, t in sr.items():
        print(f"  {label:<28s} {1e3 * t:>9.2f} ms  {t / base:>7.2f}x simulate")
    print(f"ratio MEKF / VQF's C++ per sample (same samples, same process): "
          f"{sr['MEKF (numba, compiled)'] / sr['VQF (C++)']:.2f}x")

    if args.no_book:
        print("\nbook build: skipped (--no-book)")
    else:
        print("\nbook build (scripts/build_book.sh, the default book, into a temporary BUILD_DIR) ...",
              flush=True)
        seconds, status = book_build_time()
        print(f"book build: {seconds:.0f} s" + ("" if status == 0 else f" (FAILED, exit {status})"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
