#!/usr/bin/env bash
# Build the Jupyter Book (1.x) whose root is the repository root.
#   VENV       virtualenv holding jupyter-book (default: .venv, made by `make venv`)
#   SCENARIO   a TOML scenario file: build the whole book under it into _build/<stem>/html
#   BEAUFORT   a Beaufort number 0-12: build the paper's scenario in that sea into
#              _build/beaufort<N>/html (with SCENARIO: that scenario in that sea)
#   BUILD_DIR  directory that receives html/, .doctrees/, jupyter_execute/
#              (default: _build). jupyter-book always writes to <path-output>/_build,
#              so BUILD_DIR must be named `_build`; its parent is passed as --path-output.
#   BOOK_ROOT  folder holding _config.yml and _toc.yml (default: the repository root);
#              BUILD_DIR is then relative to it (used by tests/test_book_failure.py)
#   SHIPEKF_BOOK_JOBS  notebooks executed at once (default: the number of cores)
#   SHIPEKF_BOOK_TIMEOUT  seconds one notebook may run in all (default: shipekf.book.execute's
#              NOTEBOOK_TIMEOUT); a notebook still running then fails the build, by name
# Every notebook is executed from scratch (shipekf.book.execute, in parallel, into the
# build's emptied jupyter-cache, which Sphinx reads meanwhile, each notebook once it is
# cached); any cell error or Sphinx warning (-W, with -n nitpicky references) makes the
# build, and this script, fail.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

VENV="${VENV:-.venv}"
BUILD_DIR="${BUILD_DIR:-_build}"
JB="$VENV/bin/jupyter-book"
case "$JB" in /*) ;; *) JB="$PWD/$JB" ;; esac
PY="$(dirname "$JB")/python"

if [[ ! -x "$JB" ]]; then
    echo "error: $JB not found; run 'make venv' first (or set VENV)" >&2
    exit 2
fi
SCENARIO="${SCENARIO:-}"
BEAUFORT="${BEAUFORT:-}"
NAME=""
if [[ -n "$SCENARIO" || -n "$BEAUFORT" ]]; then
    # validate first, with the package's own messages (exit 2 on bad input)
    NAME=$("$VENV/bin/python" -m shipekf.book.variant "$SCENARIO" "$BEAUFORT") || exit 2
    if [[ -n "$SCENARIO" ]]; then export SHIPEKF_SCENARIO="$(cd "$(dirname "$SCENARIO")" && pwd)/$(basename "$SCENARIO")"; fi
    if [[ -n "$BEAUFORT" ]]; then export SHIPEKF_BEAUFORT="$BEAUFORT"; fi
    BUILD_DIR="_build/$NAME/work/_build"
    echo "building the book for scenario '$NAME' into _build/$NAME/html"
fi
if [[ "$(basename "$BUILD_DIR")" != "_build" ]]; then
    echo "error: BUILD_DIR must end in '_build' (jupyter-book appends _build itself), got '$BUILD_DIR'" >&2
    exit 2
fi
PATH_OUTPUT="$(dirname "$BUILD_DIR")"

export MPLBACKEND="${MPLBACKEND:-Agg}"
export PYTHONHASHSEED="${PYTHONHASHSEED:-0}"
export PATH="$(dirname "$JB"):$PATH"
if [[ -n "${BOOK_ROOT:-}" ]]; then
    cd "$BOOK_ROOT"
fi

rm -rf "$BUILD_DIR/html" "$BUILD_DIR/.doctrees" "$BUILD_DIR/jupyter_execute"

start=$(date +%s)
status=0
# Every notebook is executed from scratch, several at once, into this build's own (emptied)
# jupyter-cache; the build takes the outputs from there, with _config.yml's copy that says
# execute_notebooks: cache (CONFIG).  The executor and Sphinx run side by side: Sphinx reads
# the pages, and each notebook once the executor has marked it in READY (the book's
# await_notebooks extension; a failed notebook stops the build there).  The cache and the
# marks are deleted when this script exits, and an executor still running is stopped.
CACHE="$BUILD_DIR/.jupyter_cache"
CONFIG="$BUILD_DIR/_config.cache.yml"
READY="$BUILD_DIR/.notebooks_ready"
mkdir -p "$BUILD_DIR"
EXEC_PID=""
cleanup() {
    if [[ -n "$EXEC_PID" ]]; then kill "$EXEC_PID" 2>/dev/null || true; wait "$EXEC_PID" 2>/dev/null || true; fi
    rm -rf "$CACHE" "$CONFIG" "$READY"
}
trap cleanup EXIT
rm -rf "$CACHE" "$READY"
"$PY" -m shipekf.book.execute "$CACHE" --config "$CONFIG" --config-only || status=$?
# numba's kernels compiled once, here, when an edit to the package made their cache stale:
# otherwise the notebooks running side by side each compile the same kernels into the same
# cache at once, which numba does not guard against (a kernel died once while two compiled
# the MEKF); a second or two when the cache is fresh.
if [[ $status -eq 0 ]]; then "$PY" -m shipekf.warmup || status=$?; fi
if [[ $status -eq 0 ]]; then
    "$PY" -m shipekf.book.execute "$CACHE" --ready "$READY" &
    EXEC_PID=$!
    SHIPEKF_BOOK_READY="$READY" SHIPEKF_BOOK_EXECUTOR_PID="$EXEC_PID" \
        "$JB" build . --path-output "$PATH_OUTPUT" --config "$CONFIG" --all -W -n --keep-going || status=$?
    exec_status=0
    wait "$EXEC_PID" || exec_status=$?       # every failing notebook's traceback is printed by now
    EXEC_PID=""
    if [[ $exec_status -ne 0 ]]; then status=$exec_status; fi   # the executor's failure is the cause
fi
elapsed=$(( $(date +%s) - start ))

if [[ $status -ne 0 ]]; then
    echo "book build FAILED (exit $status) after ${elapsed} s; see the log above (a failing notebook's traceback is printed there)" >&2
    exit "$status"
fi
if [[ -n "$NAME" ]]; then
    rm -rf "_build/$NAME/html"
    mv "$BUILD_DIR/html" "_build/$NAME/html"
    echo "book for '$NAME' built in ${elapsed} s: _build/$NAME/html/index.html"
else
    echo "book built in ${elapsed} s"
fi
