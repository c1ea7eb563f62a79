"""shipekf.core.jit: a cached kernel cannot outlive an edit of any source it compiles.

Two throw-away modules in a package of their own: ``dep.py`` holds a jitted function and a
constant, ``main.py`` a jitted kernel that calls it.  Each run is a fresh interpreter that
loads ``main.run`` from numba's cache when it can.  After an edit of ``dep.py`` alone (``main.py``
untouched), numba's own cache serves the stale kernel; the source-keyed one compiles again and
gives the new result.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

DEP = """
{njit_import}
SCALE = {scale}

@njit
def scaled(x):
    return SCALE * x
"""
MAIN = """
{njit_import}
from kpkg.dep import scaled

@njit
def run(x):
    return scaled(x) + 1.0
"""
PROBE = ("import json, kpkg.main as m; v = m.run(1.0); "
         "print(json.dumps({'value': v, 'hits': sum(m.run.stats.cache_hits.values())}))")
IMPORTS = {"source-keyed": "from shipekf.core.jit import njit", "numba": "from numba import njit as _nj\nnjit = _nj(cache=True)"}


def _write(root: Path, kind: str, scale: float) -> None:
    pkg = root / "kpkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "dep.py").write_text(textwrap.dedent(DEP.format(njit_import=IMPORTS[kind], scale=scale)))
    main = pkg / "main.py"
    if not main.exists():                      # main.py is written once and never touched again
        main.write_text(textwrap.dedent(MAIN.format(njit_import=IMPORTS[kind])))


def _run(root: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), *sys.path]))
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("kind", ["source-keyed", "numba"])
def test_an_edit_of_a_dependency_is_compiled_in(tmp_path, kind):
    _write(tmp_path, kind, 1.0)
    first = _run(tmp_path)
    again = _run(tmp_path)
    assert (first["value"], again["value"]) == (2.0, 2.0)
    assert first["hits"] == 0 and again["hits"] == 1, (first, again)      # the cache is used
    _write(tmp_path, kind, 3.0)                                           # edit dep.py only
    after = _run(tmp_path)
    if kind == "source-keyed":
        assert after["value"] == 4.0 and after["hits"] == 0, after
        assert _run(tmp_path) == {"value": 4.0, "hits": 1}               # and is cached again
    else:                                       # numba's own cache: the stale kernel (why jit.py exists)
        assert after["value"] == 2.0 and after["hits"] == 1, after


def test_the_package_kernels_use_the_source_keyed_cache():
    """Every jitted function of the package caches through shipekf.core.jit; the MEKF kernel's
    key covers every module of its package it compiles in."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import shipekf
    from shipekf.core.jit import SourceKeyedCache, source_files

    seen = 0
    for info in pkgutil.walk_packages(shipekf.__path__, "shipekf."):
        if info.name.startswith(("shipekf.book", "shipekf.cli", "shipekf.bench")):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == info.name:
                assert isinstance(obj._cache, SourceKeyedCache), f"{info.name}.{name}"
                seen += 1
    assert seen > 30
    files = {p.name for p in source_files("shipekf.filters.mekf.kernel")}
    assert {"kernel.py", "covariance.py", "model.py", "level.py", "rotations.py", "conventions.py"} <= files
    assert "plots.py" not in files and "run.py" not in files
    batch = {p.name for p in source_files("shipekf.filters.batch_kernel")}
    assert "batch_step.py" in batch


def test_cache_may_not_be_given():
    from shipekf.core.jit import njit

    with pytest.raises(ValueError, match="always caches"):
        njit(cache=False)
