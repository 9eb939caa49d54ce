# fenics_sph: `make demo` and `make test` each create .venv when it is missing.
#
#   make demo            run the shipped deck (SPH sphere onto a steel plate) with fenics-sph,
#                        writes ParaView files and a PNG of the energies
#   make test            ruff (lint and format), then the suite in serial and under `mpiexec -n 2`
#   make lint            ruff and mypy (the type check takes about 30 s of CPU on a clean clone)
#   make bench           print the benchmark figures
#   make validate        run every validation case and write docs/validation.md (about an hour
#                        on 2 cores; VALIDATE_FLAGS=--reuse rebuilds the page from earlier runs)
#   make docs            the HTML documentation in docs/_build/html (warnings are errors)
#   PYTHON=/path/python  choose the interpreter that creates .venv (Python >= 3.12)
#   INSTALLER=pip        install .venv with pip instead of uv
#   EXTRAS=              install without the dolfinx-solver-real wheel (conda/Docker DOLFINx:
#                        also set VENV_FLAGS=--system-site-packages)

SHELL := /bin/bash
VENV ?= .venv
EXTRAS ?= [dolfinx]
VENV_FLAGS ?=
VPY := $(VENV)/bin/python
NP ?= 2
WORKERS ?= 2
DEMO_OUT ?= demo_out
# the deck `make demo` runs (regenerate it with demos/decks/make_projectile_plate.py)
DEMO_DECK ?= demos/decks/sph_projectile_plate.k
# The installer of .venv: uv (from PyPI into .venv; the same packages as pip, fetched and
# byte-compiled in parallel: a fresh .venv in about 20 s instead of 65 s), or pip (INSTALLER=pip;
# always with VENV_FLAGS, whose system site-packages uv would not see). The byte-compiling is not
# optional: with PYTHONDONTWRITEBYTECODE set (as on this host) Python never writes .pyc files, and
# every process then compiles NumPy's, Numba's and DOLFINx's sources again (the warm demo 2x slower).
INSTALLER ?= uv
PIP_INSTALL = $(VPY) -m pip install --quiet --upgrade "pip>=25.1" && $(VPY) -m pip install --quiet
# One Numba thread per rank under mpiexec (2 cores); passive OpenMP waits on shared hosts.
export OMP_WAIT_POLICY ?= passive

define find_python
$(shell \
  for c in "$(PYTHON)" python3.12 python3.13 python3 python \
           $$HOME/.pyenv/versions/3.12*/bin/python3 $$HOME/.pyenv/versions/3.13*/bin/python3; do \
    [ -n "$$c" ] || continue; \
    p=$$(command -v "$$c" 2>/dev/null) || continue; \
    "$$p" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null \
      && { echo "$$p"; break; }; \
  done)
endef

.PHONY: demo test test-serial test-mpi lint ruff bench validate clean venv docs

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	@if [ ! -x "$(VPY)" ]; then \
	  py="$(strip $(call find_python))"; \
	  if [ -z "$$py" ]; then \
	    echo "error: no Python >= 3.12 found (tried PYTHON=, python3.12, python3.13, python3, pyenv)."; \
	    echo "Install Python 3.12 (e.g. 'pyenv install 3.12.1' or 'apt-get install python3.12 python3.12-venv')"; \
	    echo "or run 'make PYTHON=/path/to/python3.12 ...'."; \
	    exit 1; \
	  fi; \
	  echo "creating $(VENV) with $$py"; \
	  "$$py" -m venv $(VENV_FLAGS) $(VENV) || exit 1; \
	fi
	@if [ "$(INSTALLER)" = uv ] && [ -z "$(VENV_FLAGS)" ] && $(VPY) -m pip install --quiet uv; then \
	  echo "installing with uv (INSTALLER=pip to use pip)"; \
	  $(VPY) -m uv pip install --quiet --compile-bytecode --python $(VPY) -e ".$(EXTRAS)" --group dev \
	    || { echo "uv failed: installing with pip"; $(PIP_INSTALL) -e ".$(EXTRAS)" --group dev; }; \
	else \
	  $(PIP_INSTALL) -e ".$(EXTRAS)" --group dev; \
	fi
	@touch $@

demo: venv
	$(VENV)/bin/fenics-sph run $(DEMO_DECK) --out $(DEMO_OUT) --json $(DEMO_OUT)/summary.json
	@echo "ParaView: open $(DEMO_OUT)/simulation.pvd (particles and plate; the plate also as"
	@echo "  $(DEMO_OUT)/part_2.bp); energies: $(DEMO_OUT)/energies.png, $(DEMO_OUT)/glstat.csv,"
	@echo "  $(DEMO_OUT)/matsum.csv; final states: $(DEMO_OUT)/particles_final.csv,"
	@echo "  $(DEMO_OUT)/nodes_final.csv; figures: $(DEMO_OUT)/summary.json"

ruff: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# mypy is not part of `make test`: on a clean clone it checks the package and the stubs of
# NumPy and DOLFINx from scratch (30 s of CPU, 25 of them in the package), where a run of the
# tests is what `make test` is for; `.ci/run` runs both.
lint: ruff
	$(VENV)/bin/mypy

# The suite writes .pyc files (into __pycache__/, ignored by git) even where the environment sets
# PYTHONDONTWRITEBYTECODE: each pytest process (2 xdist workers, 2 ranks) otherwise rewrites the
# asserts of all test modules again (8.3-8.8 s of CPU to collect against 4.4-4.7 s), and each
# demo or deck run in a subprocess compiles the package's sources again.
SUITE_ENV = PYTHONDONTWRITEBYTECODE=

# the serial suite in WORKERS pytest-xdist processes (one per core; WORKERS=0 runs it in one)
test-serial: venv
	$(SUITE_ENV) $(VPY) -m pytest -q -p no:cacheprovider -n $(WORKERS)

# --timeout: a test that fails on one rank only leaves the other waiting in a collective; the
# longest test takes about 60 s at load 6, so a hang ends the pass after 5 minutes, not 15
test-mpi: venv
	$(SUITE_ENV) NUMBA_NUM_THREADS=1 $(VENV)/bin/mpiexec -n $(NP) $(VPY) -m mpi4py -m pytest -q \
	  -p no:cacheprovider -m "not serial" --timeout 300 --timeout-method thread

test: ruff test-serial test-mpi

docs: venv
	@if $(VPY) -m uv --version >/dev/null 2>&1; then \
	  $(VPY) -m uv pip install --quiet --python $(VPY) --group docs; \
	else $(PIP_INSTALL) --group docs; fi
	$(VPY) -m sphinx -E -W --keep-going -q -b html docs docs/_build/html

bench: venv
	$(VPY) benchmarks/neighbours.py

VALIDATE_FLAGS ?=
validate: venv
	$(VPY) demos/validate.py --work $(DEMO_OUT)/validate $(VALIDATE_FLAGS)

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache .ruff_cache docs/_build docs/demos
