# tmkit for ROS 2. Every target runs inside env.sh (venv + workspace + loopback-only DDS).
SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
ENV := source ./env.sh &&
PYTEST_ARGS ?=
# pytest-xdist workers of make test / test-fast (each with its own ROS_DOMAIN_ID, conftest.py);
# 0 runs the tests in the one pytest process
TEST_JOBS ?= 2

.PHONY: help setup lint format test test-fast test-unit test-system bench demo figures fuzz soak clean distclean

help:
	@echo "make setup   - install everything into .venv and build ros_ws (idempotent)"
	@echo "make lint    - ruff: lint rules and formatting (configuration in pyproject.toml)"
	@echo "make format  - ruff: apply the formatting and the safe fixes"
	@echo "make test    - set up if needed, then run the whole test suite (TEST_JOBS=2 workers)"
	@echo "make test-fast - the inner loop: no system and no slow tests (under a minute on 2 cores)"
	@echo "make bench   - run the benchmarks and print their tables"
	@echo "make demo    - the main job: plan, execute, check and record the Sussman anomaly"
	@echo "make figures - redraw every picture of the README and docs/ (docs/images, scripts/figures.sh)"
	@echo "make fuzz    - fuzz the plan-file parser and the scene loader (FUZZ_SECONDS per campaign)"
	@echo "make soak    - start, use and stop every node SOAK_CYCLES (50) times per case beside 4 CPU-bound processes"
	@echo "make clean   - remove ros_ws build/install/log (make distclean also removes .venv)"

setup:
	@bash scripts/setup.sh

lint: setup
	@$(ENV) ruff check . && ruff format --check .

format: setup
	@$(ENV) ruff check --fix . && ruff format .

test: setup
	@$(ENV) pytest -n $(TEST_JOBS) --dist load $(PYTEST_ARGS)

test-fast: setup
	@$(ENV) pytest -q -n $(TEST_JOBS) --dist load -m "not system and not slow" $(PYTEST_ARGS)

test-unit: setup
	@$(ENV) pytest -m "not system" $(PYTEST_ARGS)

test-system: setup
	@$(ENV) pytest -m system $(PYTEST_ARGS)

bench: setup
	@$(ENV) tmkit bench all

demo: setup
	@$(ENV) tmkit demo

figures: setup
	@bash scripts/figures.sh

FUZZ_SECONDS ?= 180
# every node started, used and stopped SOAK_CYCLES times per case beside four CPU-bound processes
SOAK_CYCLES ?= 50
soak: setup
	@$(ENV) TMKIT_STOP_CYCLES=$(SOAK_CYCLES) TMKIT_STOP_HOGS=4 pytest -q -n 0 -p no:cacheprovider tests/test_node_stop.py $(PYTEST_ARGS)

fuzz: setup
	@$(ENV) python -m tmkit_planner.bench.fuzz --seconds $(FUZZ_SECONDS)

clean:
	rm -rf ros_ws/build ros_ws/install ros_ws/log

distclean: clean
	rm -rf .venv
