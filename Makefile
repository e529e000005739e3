# Thin targets over uv. Each one installs uv first if it is missing (from PyPI, with pip).
PYTHON ?= python3
UV := $(shell command -v uv 2>/dev/null || echo "$(PYTHON) -m uv")
CARGO_MANIFEST := capeval/Cargo.toml

.PHONY: help bootstrap sync test test-fast test-rust test-python lint capeval-serve capeval-demo visuomotor-demo visuomotor-cube visuomotor-compare bench clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-14s %s\n", $$1, $$2}'

bootstrap:  ## install uv if it is missing
	@command -v uv >/dev/null 2>&1 || $(PYTHON) -m uv --version >/dev/null 2>&1 \
		|| $(PYTHON) -m pip install --quiet uv

sync: bootstrap  ## create .venv with both products (builds the Rust core) and the dev tools
	$(UV) sync --locked

test: sync lint test-rust test-python  ## set up and run every test (what CI runs)

test-fast: sync  ## every Python test not marked slow, both products at once (minutes)
	@$(MAKE) --no-print-directory test-python PYTEST_ARGS='-m "not slow"'

test-rust:
	cargo test --manifest-path $(CARGO_MANIFEST) --workspace --quiet

# The two products' suites share nothing (capeval alone uses PostgreSQL, METEOR's cache and
# Java; visuomotor alone MuJoCo, JAX and Ray), so they run at once, one pytest each, on
# the 2 cores: visuomotor's streams, capeval's is printed when both are done. capeval's
# is the shorter (22 min against 30 in a fresh-clone CI), so it also takes the
# visuomotor tests below and both end at about the same time.
BESIDE_CAPEVAL := visuomotor/tests/sampling visuomotor/tests/reproduce/test_pipeline.py
test-python:
	@mkdir -p test-artifacts
	@MUJOCO_GL=egl $(UV) run --no-sync pytest capeval/tests $(BESIDE_CAPEVAL) $(PYTEST_ARGS) \
	    > test-artifacts/pytest-capeval.log 2>&1 & \
	capeval=$$!; \
	MUJOCO_GL=egl $(UV) run --no-sync pytest visuomotor/tests \
	    $(addprefix --ignore=,$(BESIDE_CAPEVAL)) $(PYTEST_ARGS); visuomotor=$$?; \
	wait $$capeval; capeval_status=$$?; \
	echo "===== capeval tests and $(BESIDE_CAPEVAL) (also in test-artifacts/pytest-capeval.log) ====="; \
	cat test-artifacts/pytest-capeval.log; \
	echo "visuomotor tests: exit $$visuomotor; capeval tests: exit $$capeval_status"; \
	exit $$(( visuomotor || capeval_status ))

lint: sync  ## ruff over both products; the import contracts of pyproject.toml (layers, no cycles); capeval's stub of its Rust core
	$(UV) run --no-sync ruff check capeval visuomotor
	$(UV) run --no-sync lint-imports
	$(UV) run --no-sync python -m mypy.stubtest capeval._core

capeval-serve: sync  ## run the evaluation server with its demo challenge (SQLite file)
	$(UV) run --no-sync capeval serve

capeval-demo: sync  ## score the official fakecap sample (1,000 val2014 images)
	$(UV) run --no-sync capeval score \
		capeval/examples/captions_val2014_fakecap1000_refs.json \
		capeval/examples/results_val2014_fakecap1000.json

visuomotor-demo: sync  ## learn 2D peg insertion controllers; writes runs/peg2d/
	MUJOCO_GL=egl $(UV) run --no-sync visuomotor train visuomotor/experiments/peg2d.toml

visuomotor-compare: sync  ## the comparison with prior methods on every task, on Ray; writes runs/compare/
	MUJOCO_GL=egl $(UV) run --no-sync visuomotor compare visuomotor/experiments/compare/*.toml \
	    --ray --out runs/compare

visuomotor-cube: sync  ## the visuomotor cube experiment, all phases and baselines; writes runs/cube_pipeline/
	MUJOCO_GL=egl $(UV) run --no-sync visuomotor pipeline \
	    visuomotor/experiments/cube_controllers.toml visuomotor/experiments/cube_full_state.toml \
	    visuomotor/experiments/cube_end_to_end.toml --out runs/cube_pipeline

bench: sync  ## capeval vs pycocoevalcap side by side (METEOR, and one very long caption), bootstrap vs numpy; visuomotor iterations, Ray sampling
	$(UV) run --no-sync python capeval/benches/bench_evaluate.py
	$(UV) run --no-sync python capeval/benches/bench_meteor.py
	$(UV) run --no-sync python capeval/benches/bench_meteor_long.py
	$(UV) run --no-sync python capeval/benches/bench_bootstrap.py
	MUJOCO_GL=egl $(UV) run --no-sync python visuomotor/benches/bench_iteration.py
	MUJOCO_GL=egl $(UV) run --no-sync python visuomotor/benches/bench_sampling.py
	MUJOCO_GL=egl $(UV) run --no-sync python visuomotor/benches/bench_gps_iteration.py
	$(UV) run --no-sync python visuomotor/benches/bench_conv.py

clean:  ## remove build outputs and the virtual environment
	rm -rf .venv capeval/target
