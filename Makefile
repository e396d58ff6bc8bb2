# The two README commands: `make demo` (main job on bundled data) and `make test` (lint, types, the whole suite).
# Developer targets: unit (fast layer, no DDS), lint (ruff), typecheck (mypy), bench (benchmark report), bags, colcon.
SHELL := /bin/bash
.PHONY: demo test setup unit lint typecheck bench bags params colcon clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh

test: setup lint typecheck
	@bash scripts/test.sh

unit: setup
	@bash scripts/unit.sh

lint: setup
	@bash scripts/lint.sh ruff

typecheck: setup
	@bash scripts/lint.sh mypy

# QUICK=1: each benchmark's reducing options (a smoke run); STAGES="ukf carver": a subset.
bench: setup
	@bash scripts/bench.sh $(if $(filter 1,$(QUICK)),--quick) $(STAGES)

bags: setup
	@source scripts/env.sh && .venv/bin/python -m hand_sim make-bags --out bags

params: setup
	@source scripts/env.sh && .venv/bin/python scripts/params.py

colcon: setup
	@source scripts/env.sh && .venv/bin/colcon build --base-paths src --build-base build --install-base install

clean:
	rm -rf build install log out
