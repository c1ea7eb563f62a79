#!/usr/bin/env bash
# `make venv`: a new venv at $VENV (default .venv) holding every pin of environment.txt, the
# package (editable, --no-deps), the "python3" kernel spec, and every numba kernel compiled
# into its cache.  `make bench --setup` times this same script in a temporary directory.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
VENV=${VENV:-.venv}

"$PYTHON" -m venv "$VENV"
"$VENV/bin/pip" install --quiet --upgrade pip
# --no-compile: pip byte-compiles the installed files one at a time (25 of its 39 s here);
# compileall does the same files below, on every core, beside the kernels' compile.
"$VENV/bin/pip" install --no-compile -r environment.txt
"$VENV/bin/pip" install --no-deps -e .
# Kernel "python3" = this venv's python.  MPLBACKEND=Agg (set by `make book` and the tests)
# would be inherited by the kernel and suppress every inline figure, so the kernel spec pins
# the (Agg-based, GUI-free) inline backend for notebooks.
"$VENV/bin/python" -m ipykernel install --sys-prefix --name python3 \
    --env MPLBACKEND module://matplotlib_inline.backend_inline
site=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')
log="$VENV/compileall.log"
"$VENV/bin/python" -m compileall -q -j 0 "$site" >"$log" 2>&1 &
compiling=$!
# if the warm-up fails, the byte-compile is stopped before the script exits (nothing is left
# writing into the venv, or into the temporary directory `make bench --setup` then removes)
trap 'kill "$compiling" 2>/dev/null || true; wait "$compiling" 2>/dev/null || true' EXIT
MPLBACKEND=Agg "$VENV/bin/python" -m shipekf.warmup
# as pip does, a file that does not byte-compile is left to be compiled when imported
wait "$compiling" || echo "make venv: compileall could not byte-compile some files under $site (see $log)" >&2
trap - EXIT
