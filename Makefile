# One command to set up and run the demo, one to set up and run the tests.
# The set-up makes .venv and installs the CPU build of torch first (an unpinned torch would pull
# a multi-GB CUDA build), then this package with its dev extra.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
DEMO_RUN := runs/demo_$(shell date +%Y%m%d_%H%M%S)

.PHONY: setup demo test lint bench

$(BIN)/mh-mujoco: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "torch==2.13.0"
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@

setup: $(BIN)/mh-mujoco

demo: setup
	$(BIN)/mh-mujoco tasks
	$(BIN)/mh-mujoco eval spread_mid --policy heuristic --episodes 20
	$(BIN)/mh-mujoco eval spread_mid --policy random --episodes 20
	$(BIN)/mh-mujoco train spread_mid --algo mhddpg --episodes 128 --num-envs 32 --out $(DEMO_RUN)
	$(BIN)/mh-mujoco eval $(DEMO_RUN) --episodes 20
	$(BIN)/mh-mujoco rollout spread_mid --policy heuristic --episodes 2 --out $(DEMO_RUN)/heuristic.rollout.npz --video $(DEMO_RUN)/heuristic.mp4
	$(BIN)/mh-mujoco rollout $(DEMO_RUN) --episodes 2 --out $(DEMO_RUN)/mhddpg.rollout.npz
	@echo "Watch them: $(BIN)/mh-mujoco view $(DEMO_RUN)  (then open http://127.0.0.1:8080), or play $(DEMO_RUN)/heuristic.mp4"

test: setup
	bash tools/ensure_chromium.sh  # the real-browser viewer test needs Debian's chromium
	$(BIN)/python -m pytest -q

lint: setup
	$(BIN)/ruff check mh_mujoco tests tools tasks

bench: setup
	$(BIN)/mh-mujoco bench
