# nhcodegen: the two set-up commands are `make demo` and `make test` (see README.md).
PY ?= python3
VENV := .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: all venv derive demo test bench lint clean

all: test

$(STAMP): pyproject.toml setup.py
	@test -x $(PYTHON) || $(PY) -m venv $(VENV)
	$(PYTHON) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

venv: $(STAMP)

# `make derive` always rewrites generated/ for every robot in derive/
derive: $(STAMP)
	$(PYTHON) -m nhcodegen.cli derive

# demo re-derives only the robots whose generated files do not carry the digest of their description
# and of this toolchain (file times say nothing in a fresh clone)
demo: $(STAMP)
	$(PYTHON) -m nhcodegen.cli derive -q --if-stale
	$(PYTHON) -m nhcodegen.cli simulate fukao2000 --backend c --compare --out results/fukao2000
	@echo
	$(PYTHON) -m nhcodegen.cli plan gnron_circle --out results/gnron_circle
	$(PYTHON) -m nhcodegen.cli simulate plan_track --out results/plan_track

# with Python's default of writing bytecode caches (git ignores __pycache__) whatever the environment
# sets: the run's 80-odd Python processes then compile the package, the tests and the generated modules
# once, not each for itself
test: $(STAMP)
	PYTHONDONTWRITEBYTECODE= $(PYTHON) -m pytest -q -n auto --dist loadfile --no-loadscope-reorder

bench: $(STAMP)
	$(PYTHON) benchmarks/run.py

# ruff on everything, mypy on the packages (configuration: [tool.mypy] in pyproject.toml)
lint: $(STAMP)
	$(PYTHON) -m ruff check nhcodegen derive tests benchmarks examples
	$(PYTHON) -m mypy

clean:
	rm -rf results build *.egg-info .pytest_cache
