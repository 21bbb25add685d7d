# The two commands: `make demo` (main job) and `make test` (lint + tests).
# Both create .venv first if it is missing.
VENV := .venv
export MUJOCO_GL ?= egl

.PHONY: setup demo test bench

setup:
	@bash scripts/setup.sh

demo: setup
	$(VENV)/bin/clipmotion demo

test: setup
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check src tests benchmarks
	$(VENV)/bin/python -m pytest -q -n 2 --dist loadgroup

bench: setup
	$(VENV)/bin/python benchmarks/run_all.py
