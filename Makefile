# nhcodegen: the two set-up commands are `make demo` and `make test` (see README.md).
PY ?= python3
VENV := .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
ROBOTS := $(basename $(notdir $(wildcard derive/[!_]*.py)))
GENERATED := $(foreach r,$(ROBOTS),generated/$(r)/__init__.py)
PIPELINE := $(shell find nhcodegen -name '*.py' -not -path '*/runtime/*') $(wildcard templates/*/*.j2)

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

# only the robots whose description or pipeline changed (used by demo)
generated/%/__init__.py: derive/%.py $(PIPELINE) | $(STAMP)
	$(PYTHON) -m nhcodegen.cli derive -q $*

demo: $(STAMP) $(GENERATED)
	$(PYTHON) -m nhcodegen.cli simulate fukao2000 --backend c --compare --out results/fukao2000
	@echo
	$(PYTHON) -m nhcodegen.cli plan gnron_circle --out results/gnron_circle
	$(PYTHON) -m nhcodegen.cli simulate plan_track --out results/plan_track

test: $(STAMP)
	$(PYTHON) -m pytest -q

bench: $(STAMP)
	$(PYTHON) benchmarks/run.py

lint: $(STAMP)
	$(PYTHON) -m ruff check nhcodegen derive tests benchmarks examples

clean:
	rm -rf results build *.egg-info .pytest_cache
