# shipekf: build infrastructure. `make book` is the one command a reader needs.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed

.PHONY: venv book test test-fast bench clean

# The venv is rebuilt whenever the pins or the package metadata change; its last step compiles
# the numba kernels into their cache (shipekf.warmup), so no first run pays for it.
# Kernel "python3" = this venv's python. MPLBACKEND=Agg (set by `make book` and the
# tests) would be inherited by the kernel and suppress every inline figure, so the
# kernelspec pins the (Agg-based, GUI-free) inline backend for notebooks.
$(STAMP): environment.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install -r environment.txt
	$(VENV)/bin/pip install --no-deps -e .
	$(VENV)/bin/python -m ipykernel install --sys-prefix --name python3 \
		--env MPLBACKEND module://matplotlib_inline.backend_inline
	MPLBACKEND=Agg $(VENV)/bin/python -m shipekf.warmup
	touch $@

venv: $(STAMP)

book: venv
	MPLBACKEND=Agg PYTHONHASHSEED=0 VENV=$(VENV) SCENARIO="$(SCENARIO)" BEAUFORT="$(BEAUFORT)" \
		bash scripts/build_book.sh

test: venv
	$(VENV)/bin/lint-imports
	MPLBACKEND=Agg $(VENV)/bin/python -m pytest -q

test-fast: venv
	$(VENV)/bin/lint-imports
	MPLBACKEND=Agg $(VENV)/bin/python -m pytest -q -m "not book and not slow"

bench: venv
	$(VENV)/bin/python -m shipekf.bench

clean:
	rm -rf _build
