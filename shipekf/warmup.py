"""``python -m shipekf.warmup``: compile every numba kernel of the package into numba's cache.

The filters' kernels are compiled with ``cache=True``: the first call in a fresh install
compiles them (tens of seconds in all) and every later process loads them from the cache
(``__pycache__`` beside the sources).  ``make venv`` runs this once after installing, so that
neither the first ``make book`` (whose notebooks run several at once and would each compile
the same kernels) nor the first ``shipekf filter`` pays for compiling.  It runs each filter
on a short simulated hull record, through the same calls the book and the command line make;
the results are thrown away.  Safe to run again: loading from the cache is quick.
"""
from __future__ import annotations

import sys
import time
import warnings


def warm_up() -> float:
    """Run every compiled filter once on a short record; returns the seconds it took."""
    from shipekf.filters.batch import ekf_batch_metrics, run_ekf_batch
    from shipekf.filters.complementary import run_complementary
    from shipekf.filters.ekf import run_ekf
    from shipekf.filters.kinematics import paper_jacobian
    from shipekf.filters.mekf import MekfConfig, run_mekf
    from shipekf.filters.mru import MruConfig, run_mru
    from shipekf.filters.peers import run_madgwick, run_mahony
    from shipekf.study.scenario import Scenario
    from shipekf.study.simulation import simulate

    start = time.perf_counter()
    sc = Scenario.paper().replace(**{"duration": 60.0, "ship.model": "rao", "sensor.accel_model": "rigid-body",
                                     "sensor.lever_arm": (5.0, 2.0, -10.0), "sensor.mag_model": "earth"})
    sims = [simulate(sc, s) for s in (0, 1)]
    imus = [s.imu for s in sims]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_ekf(imus[0], sc.ekf, engine="compiled")
        run_ekf_batch(imus, sc.ekf, store="std", jacobian=paper_jacobian)
        ekf_batch_metrics(imus, [s.euler for s in sims], [s.gyro_bias for s in sims], sc.ekf)
        run_complementary(imus[0], sc.cf)
        for imu in (imus[0], imus[0].without_mag()):
            run_mekf(imu)
            run_mekf(imu, MekfConfig.displacement_model(lever_arm=(5.0, 2.0, -10.0)))
        run_madgwick(imus[0].without_mag(), engine="numba")
        run_mahony(imus[0].without_mag(), engine="numba")
        run_mru(imus[0].without_mag(), MruConfig(lever_arm=(5.0, 2.0, -10.0), point=(20.0, 0.0, 5.0), delay_s=20.0))
    return time.perf_counter() - start


def main() -> int:
    seconds = warm_up()
    print(f"shipekf: numba kernels compiled or loaded from the cache in {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
