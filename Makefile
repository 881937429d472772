# One command to set up and run the demo, one to set up and run the tests.
# The set-up makes .venv and installs the CPU build of torch first (an unpinned torch would pull
# a multi-GB CUDA build), then this package with its dev, ray and torchrl extras (torch held at
# its version by a constraints file), then BenchMARL without its dependencies: they are in the
# torchrl extra, but for torchvision (a CUDA build on PyPI, used only for eval videos) and av.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
TORCH_VERSION := 2.13.0
BENCHMARL_VERSION := 1.5.2
export MUJOCO_GL ?= egl

.PHONY: setup demo test lint bench

$(BIN)/mh-mujoco: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "torch==$(TORCH_VERSION)"
	printf 'torch==$(TORCH_VERSION)\n' > $(VENV)/constraints.txt
	$(BIN)/python -m pip install --quiet -c $(VENV)/constraints.txt -e ".[dev,ray,torchrl]"
	$(BIN)/python -m pip install --quiet --no-deps "benchmarl==$(BENCHMARL_VERSION)"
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
