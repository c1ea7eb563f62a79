"""Notebook kernels forked from a process that has already imported what the book uses.

Each notebook of the book runs in a kernel of its own.  Started the usual way (jupyter_client
runs ``python -m ipykernel_launcher -f CONNECTION_FILE``), every kernel first spends 2-3 s of
processor time importing numpy, scipy.signal (which brings scipy.stats), pandas, matplotlib,
IPython, numba and the package before its first cell computes anything: about 30 s of
processor time for the book's 11 notebooks.  The executor's workers
(:mod:`shipekf.book.execute`) import all that once (:func:`preload`) and start each
notebook's kernel with ``os.fork`` (:class:`ForkingKernelManager`), so that the kernel begins
with those modules in memory.

Otherwise it is the kernel jupyter_client would have started: the same command-line
arguments (``-f CONNECTION_FILE``), environment and working directory, its own session and
process group, ``sys.path`` as ``ipykernel_launcher`` leaves it, stdin on ``/dev/null``, a
parent poller on the worker (so it ends if the worker dies), the BLAS thread counts and
matplotlib backend its environment names, its own exit handlers and a fresh event loop; it
ends with ``os._exit``, so none of the worker's state is torn down twice.  It does inherit the
worker's other open file descriptors, which it never uses.  Every notebook gets a
new kernel whose modules are as imported, never one that ran another notebook: what a
notebook changes dies with its kernel (``tests/test_forked_kernels.py``).  A launch command
other than ``ipykernel_launcher``'s, or another interpreter's, is started the usual way, and
so is every kernel where there is no ``os.fork``.
"""
from __future__ import annotations

import asyncio
import atexit
import importlib
import json
import os
import signal
import subprocess
import sys
import uuid

from jupyter_client import AsyncKernelManager
from jupyter_client.provisioning import LocalProvisioner

__all__ = ["PRELOAD", "preload", "kernel_sys_path", "can_fork", "ForkingKernelManager", "ForkProvisioner", "ForkedProcess"]

PRELOAD = (
    "numpy", "scipy.signal", "scipy.stats", "pandas", "matplotlib", "matplotlib.pyplot",
    "matplotlib_inline.backend_inline", "IPython", "ipykernel.kernelapp", "ipykernel.ipkernel",
    "shipekf.book.notebook", "shipekf.book.plots",
    "shipekf.filters.batch", "shipekf.filters.complementary", "shipekf.filters.ekf",
    "shipekf.filters.mekf", "shipekf.filters.mru", "shipekf.filters.peers",
    "shipekf.logs.broad", "shipekf.study.consistency", "shipekf.study.heave",
    "shipekf.study.realmotion", "shipekf.study.sweep", "shipekf.study.tuning",
    "shipekf.study.verdicts",
)
"""Modules :func:`preload` imports: those every chapter's first cells import, and the
package modules the chapters call."""


def can_fork() -> bool:
    """Whether kernels can be forked here (POSIX ``os.fork``)."""
    return hasattr(os, "fork") and os.name == "posix"


_KERNEL_PATH: list | None = None


def kernel_sys_path() -> list[str]:
    """``sys.path`` of a kernel started as a new program, before IPython adds ``""``: this
    interpreter's own, in this environment, without the entry it puts first (the script's
    folder, or the working directory, which ``ipykernel_launcher`` removes).  Asked of a new
    interpreter once per process."""
    global _KERNEL_PATH
    if _KERNEL_PATH is None:
        out = subprocess.run([sys.executable, "-c", "import sys, json; print(json.dumps(sys.path[1:]))"],
                             check=True, capture_output=True, text=True, env=dict(os.environ)).stdout
        _KERNEL_PATH = json.loads(out)
    return list(_KERNEL_PATH)


def preload(modules=PRELOAD) -> None:
    """Import ``modules`` into this process (a worker of the executor), so that the kernels
    forked from it need not.  Call it before the worker starts any kernel."""
    kernel_sys_path()
    for name in modules:
        importlib.import_module(name)


class ForkedProcess:
    """The ``subprocess.Popen``-like handle jupyter_client's provisioner keeps of a kernel
    forked by this process (its child): ``pid``, ``poll``, ``wait``, ``send_signal``,
    ``terminate``, ``kill``; no pipes."""

    stdin = stdout = stderr = None

    def __init__(self, pid: int):
        self.pid = pid
        self.returncode = None

    def _reap(self, flags: int) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, flags)
            except ChildProcessError:          # reaped elsewhere: gone, status unknown
                self.returncode = -1
                return self.returncode
            if pid != 0:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def poll(self) -> int | None:
        """The exit code once the kernel has ended (negative: the signal that ended it), else None."""
        return self._reap(os.WNOHANG)

    def wait(self, timeout: float | None = None) -> int:
        """Block until the kernel ends; its exit code.  (``timeout`` is accepted, as Popen's,
        and not used: jupyter_client calls this only once :meth:`poll` says it ended.)"""
        return self._reap(0)

    def send_signal(self, signum: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, signum)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _kernel_arguments(cmd: list[str]) -> list[str] | None:
    """The arguments after ``-m ipykernel_launcher`` in ``cmd``, when ``cmd`` runs this
    process's own interpreter (its options before ``-m``, such as ipykernel's
    ``-Xfrozen_modules=off`` for the debugger, do not change what a cell computes); None for
    any other command."""
    if len(cmd) < 3:
        return None
    try:
        same = os.path.samefile(cmd[0], sys.executable)
    except OSError:
        same = False
    for i in range(1, len(cmd) - 1):
        if cmd[i] == "-m":
            ok = same and cmd[i + 1] == "ipykernel_launcher" and all(a.startswith("-X") for a in cmd[1:i])
            return list(cmd[i + 2:]) if ok else None
    return None


def _run_kernel(arguments: list[str], env: dict, cwd: str | None, path: list[str]) -> None:
    """In the forked child: become the kernel ``python -m ipykernel_launcher ARGUMENTS``
    would be, run it, and end the process (never returns)."""
    code = 1
    try:
        os.setsid()                              # its own session and process group, as launch_kernel's
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.close(null)
        atexit._clear()                          # the worker's exit handlers are not the kernel's
        signal.signal(signal.SIGINT, signal.default_int_handler)    # a new interpreter's handlers
        for sig in (signal.SIGTERM, signal.SIGCHLD):
            signal.signal(sig, signal.SIG_DFL)
        signal.signal(signal.SIGPIPE, signal.SIG_IGN)
        sys.path[:] = path                       # IPython adds "" back (InteractiveShellApp.init_path)
        os.environ.clear()
        os.environ.update(env)
        if cwd:
            os.chdir(cwd)
        _matplotlib_backend_from_environment()
        _blas_threads_from_environment()
        asyncio.events._set_running_loop(None)  # the worker's loop is running in this frame's caller
        asyncio.set_event_loop(asyncio.new_event_loop())
        import ipykernel_launcher
        from ipykernel.kernelapp import IPKernelApp

        sys.argv = [ipykernel_launcher.__file__, *arguments]
        if env.get("JPY_PARENT_PID"):            # ipykernel read this variable when it was imported, here
            arguments = [*arguments, f"--IPKernelApp.parent_handle={int(env['JPY_PARENT_PID'])}"]
        IPKernelApp.launch_instance(argv=arguments)
        code = 0
        atexit._run_exitfuncs()                  # the kernel's own (IPython's history, temporary files)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:                        # noqa: BLE001 - report, then end the child whatever happened
        import traceback

        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
            try:
                stream.flush()
            except Exception:                    # noqa: BLE001 - a closed stream: nothing to flush
                pass
        os._exit(code)


def _matplotlib_backend_from_environment() -> None:
    """What importing matplotlib in the kernel would have set: the backend its environment's
    ``MPLBACKEND`` names (the kernel spec's inline backend, say), else the one of matplotlibrc;
    matplotlib read the worker's environment instead when the worker imported it."""
    mpl = sys.modules.get("matplotlib")
    if mpl is None:
        return
    name = os.environ.get("MPLBACKEND")
    mpl.rcParams["backend"] = name if name else dict.__getitem__(mpl.rcParamsOrig, "backend")


def _blas_threads_from_environment() -> None:
    """What loading numpy's BLAS in the kernel would have set: the thread counts its
    environment gives (:data:`shipekf.book.execute.BLAS_THREAD_VARIABLES`, one per kernel when
    notebooks run side by side); the library was loaded in a process whose environment may
    have said otherwise."""
    from threadpoolctl import threadpool_limits

    from shipekf.book.execute import BLAS_THREAD_VARIABLES

    for name in BLAS_THREAD_VARIABLES:
        value = os.environ.get(name, "").strip()
        if value.isdigit() and int(value) > 0:
            threadpool_limits(limits=int(value), user_api="openmp" if name.startswith("OMP") else "blas")


class ForkProvisioner(LocalProvisioner):
    """jupyter_client's local provisioner, except that an ``ipykernel_launcher`` kernel is
    forked from this process instead of started as a new program."""

    async def launch_kernel(self, cmd, **kwargs):
        arguments = _kernel_arguments(cmd)
        if arguments is None or not can_fork():
            return await super().launch_kernel(cmd, **kwargs)
        env = dict(kwargs.get("env") or os.environ)
        if not kwargs.get("independent"):        # as jupyter_client's launch_kernel: the kernel
            env["JPY_PARENT_PID"] = str(os.getpid())   # ends when this process does
        cwd = kwargs.get("cwd")
        path = kernel_sys_path()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            _run_kernel(arguments, env, cwd, path)   # never returns
        self.process = ForkedProcess(pid)
        self.pid = pid
        self.pgid = pid                          # the child's setsid makes it the group leader
        return self.connection_info


class ForkingKernelManager(AsyncKernelManager):
    """nbclient's default kernel manager with :class:`ForkProvisioner`: give it as
    ``kernel_manager_class`` (``nbclient.NotebookClient``, ``jupyter_cache``'s
    ``single_nb_execution``)."""

    async def _async_pre_start_kernel(self, **kw):
        if self.provisioner is None:
            self.kernel_id = self.kernel_id or kw.pop("kernel_id", str(uuid.uuid4()))
            self.provisioner = ForkProvisioner(kernel_id=self.kernel_id, kernel_spec=self.kernel_spec, parent=self)
        return await super()._async_pre_start_kernel(**kw)
