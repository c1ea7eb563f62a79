"""The warm-up's two parts (shipekf.warmup.PARTS) compile in two processes at once, so they
must share no numba function: every module that imports numba is in exactly one part, no
module of one part imports a module of the other (a kernel can only call kernels its module
imports), and what each part's warm-up function runs reaches only its own part's kernels."""
import subprocess
import sys

import grimp
import pytest

from shipekf import warmup


def test_every_kernel_module_is_in_exactly_one_part():
    listed = [m for mods in warmup.PARTS.values() for m in mods]
    assert len(listed) == len(set(listed)), "a module is in two parts"
    assert set(listed) == warmup.njit_modules()


def test_parts_import_nothing_of_each_other():
    graph = grimp.build_graph("shipekf")
    kernels = {m for mods in warmup.PARTS.values() for m in mods}

    def reached(modules):
        return set(modules).union(*(graph.find_upstream_modules(m) for m in modules)) & kernels

    for part, mods in warmup.PARTS.items():
        others = kernels - set(mods)
        for m in mods:
            crossing = graph.find_upstream_modules(m) & others
            assert not crossing, f"{m} (part {part!r}) imports {sorted(crossing)} of another part"
        drivers = warmup.driver_modules(warmup._WARMERS[part])
        assert drivers, part
        assert reached(drivers) <= set(mods), (part, sorted(reached(drivers) - set(mods)))
    # the record both processes simulate reaches no kernel at all
    assert warmup.driver_modules(warmup._record) and not reached(warmup.driver_modules(warmup._record))


def test_njit_modules_finds_the_modules_that_import_numba():
    found = warmup.njit_modules()
    assert "shipekf.warmup" not in found                  # it names numba only in prose
    assert {"shipekf.filters.mekf.kernel", "shipekf.filters.batch_step", "shipekf.filters.peers"} <= found
    assert "shipekf.core.jit" not in found and "shipekf.filters.mekf.run" not in found


def test_bad_part_and_jobs():
    with pytest.raises(ValueError, match="unknown warm-up part"):
        warmup.warm_up(("gpu",))
    proc = subprocess.run([sys.executable, "-m", "shipekf.warmup", "--jobs", "3"], capture_output=True, text=True)
    assert proc.returncode == 2 and "--jobs 3: allowed 1 or 2" in proc.stderr


def test_two_processes_run_both_parts():
    # the kernels are in the cache by now (make venv ran the warm-up), so this loads them
    proc = subprocess.run([sys.executable, "-m", "shipekf.warmup", "--jobs", "2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "numba kernels of ekf" in proc.stdout and "(two processes)" in proc.stdout
