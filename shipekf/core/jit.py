"""``njit``: numba's ``njit`` with an on-disk cache that no edit of a source it compiles can outlive.

numba's own cache (``cache=True``) keys a compiled function on its file's time stamp and its
own bytecode.  A kernel compiled in one file also holds, compiled in, every jitted function it
calls from another file and every global constant it reads from one; when one of those files
changes and the kernel's does not, numba loads the stale machine code (``tests/test_jit.py``
shows it).  The cache here adds to numba's key a SHA-256 hash of the source files of the
function's module and of every module of the same package that it imports, directly or through
another (:func:`source_files`), so that a change to any of them compiles the function again.

It is numba's cache otherwise (the same files beside the sources, or under
``NUMBA_CACHE_DIR``): :class:`SourceKeyedCache` overrides numba's ``_index_key`` only.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import sys
from pathlib import Path

import numba
from numba.core.caching import FunctionCache

__all__ = ["njit", "source_files", "sources_hash", "SourceKeyedCache"]


def _imported_modules(path: Path, module: str, package: str) -> set[str]:
    """The modules of ``package`` that the source file ``path`` (module ``module``) imports,
    absolute or relative, at any depth of its code (imports inside functions count)."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    here = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                base = base[:len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.add(name)
            out.update(f"{name}.{a.name}" for a in node.names)    # ``from pkg import submodule``
    return {m for m in out if m == package or m.startswith(package + ".")}


def _origin(module: str) -> Path | None:
    """The source file of ``module``, or None when it is not a module (an imported name)."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


@functools.lru_cache(maxsize=None)
def source_files(module: str) -> tuple[Path, ...]:
    """The source files whose code a jitted function of ``module`` may compile in: the module's
    own and those of every module of its top-level package that it imports, directly or
    through another, sorted."""
    package = module.partition(".")[0]
    seen: dict[str, Path] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _origin(name)
        if path is None:
            continue
        seen[name] = path
        todo.extend(_imported_modules(path, name, package) - set(seen))
    return tuple(sorted(set(seen.values())))


@functools.lru_cache(maxsize=None)
def sources_hash(module: str) -> str:
    """SHA-256 (hex) of the names and bytes of :func:`source_files` of ``module``."""
    h = hashlib.sha256()
    for path in source_files(module):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


class SourceKeyedCache(FunctionCache):
    """numba's ``FunctionCache`` with :func:`sources_hash` of the function's module in the
    index key (the module docstring)."""

    def _index_key(self, sig, codegen):
        key = super()._index_key(sig, codegen)
        return key + (sources_hash(self._py_func.__module__),)


def njit(function=None, **options):
    """numba's ``njit(**options)`` with :class:`SourceKeyedCache`; ``cache`` may not be given
    (it is always on).  Use as ``@njit``, ``@njit(error_model="numpy")`` or
    ``njit(inline="always")(function)``."""
    if "cache" in options:
        raise ValueError("shipekf.core.jit.njit always caches (keyed on the sources it compiles); "
                         "do not pass cache")

    def wrap(fn):
        dispatcher = numba.njit(**options)(fn)
        if fn.__module__ in sys.modules:               # a function defined in an imported module's file
            dispatcher._cache = SourceKeyedCache(fn)
        return dispatcher

    return wrap if function is None else wrap(function)
