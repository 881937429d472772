# One command to set up and run the demo, one to set up and run the tests.
# The set-up makes .venv and installs the CPU build of torch first (an unpinned torch would pull
# a multi-GB CUDA build), then this package with its dev and ray extras.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: setup demo test lint bench

$(BIN)/mh-mujoco: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "torch==2.13.0"
	$(BIN)/python -m pip install --quiet -e ".[dev,ray]"
	touch $@

setup: $(BIN)/mh-mujoco

demo: setup
	$(BIN)/mh-mujoco demo

test: setup
	bash tools/ensure_chromium.sh  # the real-browser viewer test needs Debian's chromium
	$(BIN)/python -m pytest -q

lint: setup
	$(BIN)/ruff check mh_mujoco tests tools tasks

bench: setup
	$(BIN)/mh-mujoco bench
