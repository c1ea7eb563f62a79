"""``python -m shipekf.bench`` (``make bench``): how fast the estimators are, measured side by side.

Everything printed comes from this one run on this machine; ratios are between numbers measured
here, one after the other, so they say more than the absolute figures (these machines are
shared).  The one-process engines are timed by this process's processor time (the least over
the repeats), the rest by the wall clock.  Nothing is asserted.

* One run of each engine on the same samples (the paper's scenario, 600 s at its 50 Hz unless
  ``--quick``), in microseconds per sample and as a ratio to VQF's C++ on those samples: the
  filterpy loop (:func:`shipekf.run_ekf`, on the first tenth of them), its compiled twin
  (``engine="compiled"``), the batched engine with B = 1, the complementary filter, the
  MEKF (its default, its general model and its hull model), Madgwick (compiled) and VQF.
* Batched throughput: :func:`shipekf.filters.batch.ekf_batch_metrics` and
  :func:`shipekf.run_ekf_batch` on B runs at once, in microseconds per filter-step (one
  predict + update of one run), against VQF per sample; and the whole machine, two
  processes at once each with its own runs, as ``shipekf sweep`` uses the cores.
* Cold commands, each in a fresh process: ``shipekf filter`` on a one-hour 100 Hz log (to
  ``.npz`` and to CSV, with the compiled kernels loaded from numba's cache, and compiled
  from nothing), and ``shipekf sweep --beaufort 2-9 --seeds 40``; the least wall time of the
  repeats (the compile from nothing runs once).
* The default book's build (``scripts/build_book.sh`` into a temporary ``BUILD_DIR``) with the
  time of each notebook, unless ``--no-book``; the fresh set-up (a new venv, ``pip install -r
  environment.txt``, the package, the kernel spec and the kernels compiled, as ``make venv``),
  with ``--setup`` (it needs the network or pip's cache).
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from shipekf.study.simulation import simulate_batch

REPO = Path(__file__).resolve().parent.parent


def _best(fn, repeat: int) -> float:
    """Smallest processor time of this process over ``repeat`` calls of ``fn`` (s).  Every
    engine timed with it runs on one thread, so this is its time on a core of its own; on a
    shared machine the wall time also counts the other tenants' turns, which made the ratios
    move by 20-30 % between runs."""
    out = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        out.append(time.process_time() - t)
    return min(out)


def per_sample(duration: float, repeat: int = 3) -> tuple[dict, int, float]:
    """Seconds per sample of one run of each engine on the same record (the paper's
    scenario, ``duration`` s), VQF's C++ included; the filterpy loop runs on the first tenth
    of the samples.  Returns ``({engine: s per sample}, samples, rate in Hz)``."""
    from shipekf.filters.batch import run_ekf_batch
    from shipekf.filters.complementary import run_complementary
    from shipekf.filters.ekf import run_ekf
    from shipekf.filters.mekf import MekfConfig, run_mekf
    from shipekf.filters.peers import run_madgwick, run_vqf
    from shipekf.study.scenario import Scenario
    from shipekf.study.simulation import simulate

    wave = MekfConfig(model="hull")
    general = MekfConfig(model="general")
    sc = Scenario.paper().replace(duration=duration)
    imu = simulate(sc, 0).imu
    n = len(imu)
    short = imu.slice(0, max(10, n // 10))
    warm = imu.slice(0, 50)
    for fn in (lambda i: run_ekf(i, sc.ekf, engine="compiled"), lambda i: run_complementary(i, sc.cf),
               run_mekf, lambda i: run_mekf(i, wave), lambda i: run_mekf(i, general),
               lambda i: run_madgwick(i, engine="numba")):
        fn(warm)     # load the compiled kernels (or compile them) outside the timing
    engines = {
        "EKF, filterpy loop (run_ekf)": (lambda: run_ekf(short, sc.ekf), len(short)),
        "EKF, compiled (run_ekf engine='compiled')": (lambda: run_ekf(imu, sc.ekf, engine="compiled"), n),
        "EKF, batched engine, B = 1": (lambda: run_ekf_batch([imu], sc.ekf, store="full"), n),
        "complementary filter (compiled)": (lambda: run_complementary(imu, sc.cf), n),
        "MEKF, default (here the hull model after its switch)": (lambda: run_mekf(imu), n),
        "MEKF, general model": (lambda: run_mekf(imu, general), n),
        "MEKF, hull model": (lambda: run_mekf(imu, wave), n),
        "Madgwick (compiled)": (lambda: run_madgwick(imu, engine="numba"), n),
        "VQF (C++)": (lambda: run_vqf(imu), n),
    }
    out = {}
    for _ in range(repeat):      # interleaved, so a slow spell of the machine hits all alike
        for key, (fn, samples) in engines.items():
            out[key] = min(out.get(key, np.inf), _best(fn, 1) / samples)
    return out, n, float(imu.fs)


def throughput(batch: int, duration: float, repeat: int = 1) -> dict:
    """Filter-steps per second of the batched EKF on ``batch`` runs of ``duration`` s, with
    VQF per sample on the first of them measured alongside.  The batched times include
    stacking the inputs and making the measurements."""
    from shipekf.filters.batch import ekf_batch_metrics, run_ekf_batch
    from shipekf.filters.peers import run_vqf
    from shipekf.study.scenario import Scenario

    sc = Scenario.paper().replace(duration=duration)
    steps = sc.n_samples - 1
    imus, te, tb = simulate_batch(sc, range(10_000, 10_000 + batch))
    run_ekf_batch(imus[:2], sc.ekf, store="none")
    best = {"metrics": np.inf, "batch": np.inf, "vqf": np.inf}
    for _ in range(repeat):
        for key, fn in (("metrics", lambda: ekf_batch_metrics(imus, te, tb, sc.ekf)),
                        ("batch", lambda: run_ekf_batch(imus, sc.ekf, store="none")),
                        ("vqf", lambda: [run_vqf(i) for i in imus[:20]])):
            best[key] = min(best[key], _best(fn, 1))
    return {"steps": steps, "batch": batch, "duration": duration, "metrics": batch * steps / best["metrics"],
            "batch_none": batch * steps / best["batch"], "vqf": min(20, batch) * sc.n_samples / best["vqf"]}


def _timed_worker(seeds, duration: float, repeat: int, barrier, results) -> None:
    """Simulate ``seeds``, warm up, then ``repeat`` times: wait for the other workers and time
    one pass of the batched EKF over all the runs."""
    try:
        from shipekf.filters.batch import run_ekf_batch
        from shipekf.study.scenario import Scenario

        sc = Scenario.paper().replace(duration=duration)
        imus, _, _ = simulate_batch(sc, seeds)
        run_ekf_batch(imus[:2], sc.ekf, store="none")
        times = []
        for _ in range(repeat):
            barrier.wait()
            t = time.perf_counter()
            run_ekf_batch(imus, sc.ekf, store="none")
            times.append(time.perf_counter() - t)
        results.put(times)
    except BaseException as exc:   # tell the parent, and free the other workers
        barrier.abort()
        results.put(f"{type(exc).__name__}: {exc}")


def two_processes(batch: int, duration: float, workers: int = 2, repeat: int = 1) -> float:
    """Filter-steps per second of the whole machine: ``workers`` processes at once, each with
    its own ``batch`` runs through :func:`run_ekf_batch`, started together (a barrier); all
    their steps over the slowest one's time, best of ``repeat`` passes.  This is how
    :func:`shipekf.study.sweep.run_sweep` uses the cores."""
    import multiprocessing

    from shipekf.study.scenario import Scenario

    steps = Scenario.paper().replace(duration=duration).n_samples - 1
    ctx = multiprocessing.get_context("spawn")
    barrier, results = ctx.Barrier(workers), ctx.Queue()
    procs = [ctx.Process(target=_timed_worker, args=(range(20_000 + w * batch, 20_000 + (w + 1) * batch),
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
    return workers * batch * steps / np.array(got).max(axis=0).min()


def _shipekf(*args, env=None, cwd=None) -> tuple[float, int, str]:
    """Wall time, exit status and stderr tail of the ``shipekf`` command in a fresh process."""
    exe = Path(sys.executable).with_name("shipekf")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "shipekf.cli"]
    t = time.perf_counter()
    proc = subprocess.run(cmd + list(args), env=env, cwd=cwd, capture_output=True, text=True)
    tail = [ln for ln in proc.stderr.splitlines() if ln.strip()][-1:] or [""]
    return time.perf_counter() - t, proc.returncode, tail[0][:200]


def _shipekf_best(*args, env=None, repeat: int = 1) -> tuple[float, int, str]:
    """:func:`_shipekf` run ``repeat`` times: the least wall time (the run the machine's other
    tenants disturbed least), and the first failure's status and stderr tail, if any."""
    runs = [_shipekf(*args, env=env) for _ in range(max(1, repeat))]
    failed = [r for r in runs if r[1] != 0]
    return failed[0] if failed else min(runs)


def cold_commands(log_seconds: float, sweep_seeds: int, repeat: int = 1) -> dict:
    """Wall times (s) of cold ``shipekf`` commands, each a fresh process: ``filter`` on a
    simulated log of ``log_seconds`` at 100 Hz (numba's cache as installed, then an empty
    one, so everything is compiled), ``filter --filter paper-ekf``, and ``sweep
    --beaufort 2-9 --seeds sweep_seeds``.  Each is the least of ``repeat`` runs, except the
    compile from nothing, which runs once (each run needs an empty cache of its own)."""
    from shipekf.logs.broad import Recording, save_broad
    from shipekf.study.scenario import Scenario
    from shipekf.study.simulation import simulate

    out = {}
    with tempfile.TemporaryDirectory(prefix="shipekf-bench-") as tmp:
        sim = simulate(Scenario.paper().replace(duration=log_seconds, fs=100.0), 0)
        n = len(sim.t)
        log = save_broad(Recording(imu=sim.imu, quat_ref=np.full((n, 4), np.nan), movement=np.ones(n, bool),
                                   fs=100.0, name="bench"), Path(tmp) / "log.npz")
        csv, npz = str(Path(tmp) / "e.csv"), str(Path(tmp) / "e.npz")
        env = dict(os.environ)
        for label, extra, run_env, n in (
                ("filter -o e.npz (MEKF, kernels from numba's cache)", ("-o", npz), env, repeat),
                ("filter -o e.csv (the same, written as text)", ("-o", csv), env, repeat),
                ("filter -o e.npz, kernels compiled from nothing", ("-o", npz),
                 dict(env, NUMBA_CACHE_DIR=str(Path(tmp) / "numba")), 1),
                ("filter -o e.npz --filter paper-ekf (compiled)", ("-o", npz, "--filter", "paper-ekf"), env, repeat)):
            out[label] = _shipekf_best("filter", str(log), *extra, env=run_env, repeat=n)
        out[f"sweep --beaufort 2-9 --seeds {sweep_seeds}"] = _shipekf_best(
            "sweep", "--beaufort", "2-9", "--seeds", str(sweep_seeds), "-o", str(Path(tmp) / "s.csv"), env=env,
            repeat=repeat)
    return out


def notebook_times(log: str) -> dict:
    """``{notebook: seconds}`` from a book build's log (:mod:`shipekf.book.execute`'s lines),
    with ``"_jobs"``, the number of notebooks run at once (0 when the log does not say)."""
    times = {m.group(1): float(m.group(2))
             # Sphinx runs beside the executor: one of its unfinished lines may come first
             for m in re.finditer(r"(?:^|\s)executed (\S+) in ([0-9.]+) s$", log, re.M)}
    jobs = re.search(r"notebooks executed in [0-9.]+ s with (\d+) jobs", log)
    times["_jobs"] = float(jobs.group(1)) if jobs else 0.0
    return times


def book_build_time(venv: str | None = None) -> tuple[float, int, dict]:
    """Seconds, exit status and ``{notebook: seconds}`` of ``scripts/build_book.sh`` into a
    temporary BUILD_DIR (the notebook times from :mod:`shipekf.book.execute`'s log; the key
    ``"_jobs"`` holds the number of notebooks it ran at once)."""
    venv = venv or os.environ.get("VENV") or str(Path(sys.prefix))
    with tempfile.TemporaryDirectory(prefix="shipekf-bench-") as tmp:
        env = dict(os.environ, VENV=venv, BUILD_DIR=str(Path(tmp) / "_build"), SCENARIO="", BEAUFORT="")
        env.setdefault("MPLBACKEND", "Agg")
        t = time.perf_counter()
        proc = subprocess.run(["bash", str(REPO / "scripts" / "build_book.sh")], cwd=REPO, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        elapsed = time.perf_counter() - t
    notebooks = notebook_times(proc.stdout)
    if proc.returncode != 0:
        tail = [ln for ln in proc.stdout.splitlines() if ln.strip()][-1:] or [""]
        print(f"  (book build failed, exit {proc.returncode}: {tail[0][:200]})")
    return elapsed, proc.returncode, notebooks


def setup_time() -> tuple[float, int]:
    """Seconds and exit status of a fresh set-up as ``make venv`` does it:
    ``scripts/make_venv.sh`` (a new venv, ``pip install -r environment.txt``, the package
    ``--no-deps -e``, the kernel spec, the byte-compile and :mod:`shipekf.warmup`) into a
    temporary directory, with an empty numba cache of its own, so every kernel is compiled."""
    with tempfile.TemporaryDirectory(prefix="shipekf-bench-venv-") as tmp:
        env = dict(os.environ, VENV=str(Path(tmp) / "venv"), PYTHON=sys.executable,
                   NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        t = time.perf_counter()
        status = subprocess.run(["bash", str(REPO / "scripts" / "make_venv.sh")],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env).returncode
        return time.perf_counter() - t, status


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m shipekf.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small sizes (for tests): B = 64 runs of 10 s")
    p.add_argument("--no-book", action="store_true", help="skip the book build")
    p.add_argument("--no-cold", action="store_true", help="skip the cold shipekf commands")
    p.add_argument("--setup", action="store_true", help="also time a fresh venv + install (network or pip cache)")
    p.add_argument("--batch", type=int, default=None, metavar="B", help="runs in the batched EKF (default 2000)")
    args = p.parse_args(argv)
    if args.quick:
        batch, duration, single_dur, repeat, log_s, seeds = 64, 10.0, 30.0, 1, 60.0, 2
    else:
        batch, duration, single_dur, repeat, log_s, seeds = 2000, 30.0, 600.0, 3, 3600.0, 40
    if args.batch is not None:
        if args.batch < 1:
            p.error("--batch must be >= 1")
        batch = args.batch

    print("shipekf bench: all numbers from this run; ratios compare numbers measured side by side")
    print("(one-process engines: the least processor time over the repeats; the two-process figure,"
          " the cold commands and the book: wall time)")
    print(f"machine: {os.cpu_count()} cores; numpy {np.__version__}; python {sys.version.split()[0]}")

    sr, n, fs = per_sample(single_dur, repeat)
    vqf = sr["VQF (C++)"]
    print(f"\nOne run of each engine on the same samples (paper scenario, {single_dur:g} s at {fs:g} Hz, "
          f"{n} samples; the filterpy loop on the first tenth)")
    for label, s in sr.items():
        print(f"  {label:<44s} {1e6 * s:>9.3f} us/sample  {s / vqf:>8.2f}x VQF")
    loop, compiled = sr["EKF, filterpy loop (run_ekf)"], sr["EKF, compiled (run_ekf engine='compiled')"]
    print(f"ratio compiled EKF / filterpy loop: {loop / compiled:.0f}x faster; "
          f"default MEKF / VQF's C++ per sample: {sr['MEKF, default (here the hull model after its switch)'] / vqf:.2f}x "
          f"(general model {sr['MEKF, general model'] / vqf:.2f}x)")

    tp = throughput(batch, duration, repeat)
    print(f"\nBatched EKF (paper scenario, B = {tp['batch']} runs of {tp['duration']:g} s = "
          f"{tp['steps']} filter-steps each)")
    for label, rate in ((f"ekf_batch_metrics, B = {tp['batch']}", tp["metrics"]),
                        (f"run_ekf_batch(store='none'), B = {tp['batch']}", tp["batch_none"]),
                        ("VQF (C++), per sample, same runs", tp["vqf"])):
        print(f"  {label:<44s} {1e6 / rate:>9.3f} us/filter-step  {tp['vqf'] / rate:>6.2f}x VQF")
    par = two_processes(batch, duration, 2, repeat)
    print(f"  {'the whole machine: 2 processes, B each':<44s} {1e6 / par:>9.3f} us/filter-step  "
          f"{tp['vqf'] / par:>6.2f}x VQF ({par / tp['batch_none']:.2f}x one process)")
    print(f"ratio batched / filterpy loop per filter-step: "
          f"{loop * tp['batch_none']:.0f}x (run_ekf_batch)")

    if args.no_cold:
        print("\ncold commands: skipped (--no-cold)")
    else:
        print(f"\nCold commands, each a fresh process (log: {log_s:g} s at 100 Hz; "
              + (f"the least wall time of {repeat} runs, the compile from nothing once)" if repeat > 1 else "one run each)"))
        for label, (seconds, status, tail) in cold_commands(log_s, seeds, repeat).items():
            print(f"  shipekf {label:<52s} {seconds:>7.1f} s" + ("" if status == 0 else f"  FAILED ({status}): {tail}"))

    if args.no_book:
        print("\nbook build: skipped (--no-book)")
    else:
        print("\nbook build (scripts/build_book.sh, the default book, into a temporary BUILD_DIR) ...", flush=True)
        seconds, status, notebooks = book_build_time()
        jobs = int(notebooks.pop("_jobs", 0))
        for name, s in sorted(notebooks.items()):
            print(f"  {name:<44s} {s:>7.1f} s")
        print(f"book build: {seconds:.0f} s" + ("" if status == 0 else f" (FAILED, exit {status})")
              + (f"; notebooks executed {jobs} at a time, {sum(notebooks.values()):.0f} s "
                 f"of notebook time" if notebooks else ""))
    if args.setup:
        seconds, status = setup_time()
        print(f"\nfresh set-up as make venv (venv, pip install -r environment.txt, the package, the kernel "
              f"spec, every numba kernel compiled): {seconds:.0f} s"
              + ("" if status == 0 else f" (FAILED, exit {status})"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
