# shipekf: build infrastructure. `make book` is the one command a reader needs.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed

.PHONY: venv book test test-fast bench clean

# The venv is rebuilt whenever the pins, the package metadata or its recipe change
# (scripts/make_venv.sh: the pins, the package, the kernel spec, then the site's byte-compile
# beside the numba kernels' compile, shipekf.warmup, so no first run pays for either).
$(STAMP): environment.txt pyproject.toml scripts/make_venv.sh
	PYTHON=$(PYTHON) VENV=$(VENV) bash scripts/make_venv.sh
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
