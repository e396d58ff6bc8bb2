# The two README commands: `make demo` (main job on bundled data) and `make test` (the whole suite).
SHELL := /bin/bash
.PHONY: demo test setup bags bench colcon clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh

test: setup
	@bash scripts/test.sh

bags: setup
	@source scripts/env.sh && .venv/bin/python -m hand_sim make-bags --out bags

bench: setup
	@bash scripts/bench.sh

colcon: setup
	@source scripts/env.sh && .venv/bin/colcon build --base-paths src --build-base build --install-base install

clean:
	rm -rf build install log out
