"""Kernels forked from a warm worker (shipekf.book.forked_kernels) are the kernels
jupyter_client would have started: same path, folder, environment, parent poller and
process group, a fresh state for every notebook, errors reported the same way."""
from __future__ import annotations

import json
import os
import re
import signal
import sys
import time

import pytest

from shipekf.book import forked_kernels as fk

pytestmark = pytest.mark.skipif(not fk.can_fork(), reason="needs os.fork")

PROBE = """
import json, os, signal, sys
import ipykernel.kernelapp as ka
import matplotlib
import threadpoolctl
app = ka.IPKernelApp.instance()
print(json.dumps({"path": sys.path, "cwd": os.getcwd(), "pid": os.getpid(), "ppid": os.getppid(),
                  "pgid": os.getpgid(0), "env": {k: os.environ.get(k) for k in ("JPY_PARENT_PID", "FK_PROBE")},
                  "poller": type(app.poller).__name__, "parent_handle": app.parent_handle,
                  "stdin": os.path.realpath("/proc/self/fd/0") if os.path.exists("/proc/self/fd/0") else None,
                  "argv": sys.argv[1:], "warm": "shipekf.study.realmotion" in sys.modules,
                  "backend": str(dict.__getitem__(matplotlib.rcParams, "backend")),
                  "blas": sorted(p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"),
                  "sigint": signal.getsignal(signal.SIGINT) is signal.default_int_handler,
                  "mark": getattr(sys.modules.get("shipekf"), "_forked_kernel_mark", None)}))
import shipekf
shipekf._forked_kernel_mark = "set by the first notebook"
"""


def _run(tmp_path, code, manager=None, name="probe"):
    import nbformat
    from jupyter_cache.executors.utils import single_nb_execution

    folder = tmp_path / name
    folder.mkdir(exist_ok=True)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(code)])
    extra = {} if manager is None else {"kernel_manager_class": manager}
    result = single_nb_execution(nb, cwd=str(folder), timeout=120, allow_errors=False, **extra)
    return nb, result, folder


def _probe(tmp_path, manager, name):
    nb, result, folder = _run(tmp_path, PROBE, manager, name)
    assert result.err is None, result.exc_string
    return json.loads(nb.cells[0].outputs[0]["text"]), folder


@pytest.fixture(scope="module")
def warm():
    fk.preload(("shipekf.study.realmotion", "ipykernel.kernelapp", "matplotlib.pyplot"))


def test_a_forked_kernel_is_the_kernel_jupyter_client_starts(tmp_path, monkeypatch, warm):
    monkeypatch.setenv("FK_PROBE", "seen")
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")    # this process loaded its BLAS with another count
    new, folder_new = _probe(tmp_path, None, "new")
    forked, folder_forked = _probe(tmp_path, fk.ForkingKernelManager, "forked")
    assert forked["warm"] and not new["warm"], "the forked kernel did not start with the worker's modules"
    assert forked["path"] == new["path"]
    assert forked["backend"] == new["backend"], "matplotlib's backend is the worker's, not the kernel's"
    assert set(forked["blas"]) == set(new["blas"]) == {1}, "BLAS threads are the worker's"
    assert forked["sigint"] == new["sigint"]
    assert (new["cwd"], forked["cwd"]) == (str(folder_new), str(folder_forked))
    for k in (new, forked):
        assert k["ppid"] == os.getpid() and k["pgid"] == k["pid"], "not this process's child in its own group"
        assert k["env"] == {"JPY_PARENT_PID": str(os.getpid()), "FK_PROBE": "seen"}
        assert (k["poller"], k["parent_handle"]) == ("ParentPollerUnix", os.getpid())
    assert forked["argv"][0] == new["argv"][0] == "-f" and forked["argv"][2:] == new["argv"][2:]
    if new["stdin"] is not None:
        assert forked["stdin"] == os.devnull


def test_every_notebook_gets_a_fresh_kernel(tmp_path, warm):
    first, _ = _probe(tmp_path, fk.ForkingKernelManager, "one")
    second, _ = _probe(tmp_path, fk.ForkingKernelManager, "two")
    assert first["mark"] is None and second["mark"] is None, "a notebook saw what the one before it set"
    assert first["pid"] != second["pid"]
    assert getattr(sys.modules["shipekf"], "_forked_kernel_mark", None) is None, "the kernel changed the worker"


def test_a_raising_cell_is_reported_as_by_a_new_kernel(tmp_path, warm):
    texts = []
    for manager in (None, fk.ForkingKernelManager):
        _, result, _ = _run(tmp_path, "raise ValueError('deliberate, from test_forked_kernels')", manager)
        assert result.err is not None
        plain = re.sub(r"\x1b\[[0-9;]*m", "", result.exc_string)
        texts.append("ValueError: deliberate, from test_forked_kernels" in plain)
    assert texts == [True, True]


def test_a_kernel_that_dies_is_reported(tmp_path, warm):
    from nbclient.exceptions import DeadKernelError

    with pytest.raises(DeadKernelError):
        _run(tmp_path, "import os\nos._exit(3)", fk.ForkingKernelManager)


def test_only_this_interpreter_running_ipykernel_launcher_is_forked():
    py = sys.executable
    assert fk._kernel_arguments([py, "-m", "ipykernel_launcher", "-f", "c.json"]) == ["-f", "c.json"]
    assert fk._kernel_arguments([py, "-Xfrozen_modules=off", "-m", "ipykernel_launcher", "-f", "c.json",
                                 "--HistoryManager.hist_file=:memory:"]) == ["-f", "c.json",
                                                                             "--HistoryManager.hist_file=:memory:"]
    assert fk._kernel_arguments([py, "-m", "other_kernel", "-f", "c.json"]) is None
    assert fk._kernel_arguments([py, "-E", "-m", "ipykernel_launcher", "-f", "c.json"]) is None
    assert fk._kernel_arguments(["/bin/sh", "-m", "ipykernel_launcher", "-f", "c.json"]) is None
    assert fk._kernel_arguments([py]) is None


def test_the_process_handle_reports_exit_codes_and_signals():
    pid = os.fork()
    if pid == 0:
        os._exit(3)
    h = fk.ForkedProcess(pid)
    assert h.wait() == 3 and h.poll() == 3
    pid = os.fork()
    if pid == 0:
        time.sleep(60)
        os._exit(0)
    h = fk.ForkedProcess(pid)
    assert h.poll() is None
    h.kill()
    assert h.wait() == -signal.SIGKILL
    h.kill()                                    # already ended: nothing to signal, no error


def test_the_executor_forks_unless_told_not_to(monkeypatch):
    from shipekf.book.execute import FORK_ENV, forking_wanted

    monkeypatch.setenv(FORK_ENV, "0")
    assert not forking_wanted()
    monkeypatch.setenv(FORK_ENV, "1")
    assert forking_wanted()
    monkeypatch.delenv(FORK_ENV)
    assert forking_wanted()
