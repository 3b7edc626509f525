# auvctl: set-up, tests, main job, benchmarks.  `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.auvctl-setup
# torch first and pinned: the CPU build on this machine's disk; a newer torch
# would pull a multi-GB CUDA build
TORCH  := torch==2.13.0

.PHONY: help setup test test-all lint compare bench clean

help:
	@echo "make setup     create .venv and install auvctl with pinned dependencies (idempotent)"
	@echo "make test      lint and run the default test suite"
	@echo "make test-all  also the slow tests"
	@echo "make compare   the main job: auvctl compare --scenarios all --runs 100 into runs/latest"
	@echo "make bench     print performance figures"

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -c constraints.txt $(TORCH)
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	@touch $(STAMP)

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: setup lint
	$(VENV)/bin/pytest

test-all: setup lint
	$(VENV)/bin/pytest -m "slow or not slow"

compare: setup
	$(VENV)/bin/auvctl compare --scenarios all --runs 100 --out runs/latest

bench: setup
	$(VENV)/bin/auvctl bench sim

clean:
	rm -rf $(VENV) runs build *.egg-info src/*.egg-info
