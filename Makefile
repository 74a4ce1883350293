# The two commands a newcomer runs: `make demo` and `make test`.
# Both bootstrap .venv on first use and reinstall when pyproject.toml changes.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
ARGS   ?=
# Names and addresses the trial certificates are valid for (every host a peer dials by).
CERT_HOSTS ?= localhost 127.0.0.1

.PHONY: demo test lint typecheck unit bench certs clean stress native

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "ftc needs Python >= 3.11, found " + sys.version.split()[0])'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev,plot,viz,ros2]'
	@touch $(STAMP)

demo: $(STAMP)
	@$(BIN)/python -m tools.native || echo "(the demo runs on the Python source)"
	$(BIN)/python -m tools.demo $(ARGS)

# The controller core and the plant's per-step modules compiled with mypyc into build/native/
# and build/native-plant/ (tools/native.py): each rebuilt when one of its modules changed, and
# used only while it is the source's build (controller/native.py, plant/native.py).
native: $(STAMP)
	@$(BIN)/python -m tools.native

# A throw-away CA and certificates for plant, controller, operator and guest in deploy/certs/
# (git-ignored), for trials of the configs in deploy/ (docs/DEPLOY.md). Replaces any there.
certs: $(STAMP)
	$(BIN)/python deploy/gen_certs.py --out deploy/certs $(foreach h,$(CERT_HOSTS),--host $(h))

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports --no-cache

typecheck: $(STAMP)
	$(BIN)/mypy --strict protocol ftccli plant controller lab ros2

# The tests that assert nothing on real time (the core and the simulator in lockstep, the
# codec, the commands' help, edges and layers as subprocesses) run two at a time; then the tests
# that start the fleet's programs or read real time, two at a time too (tests that share a
# module's rig stay on one worker: tests/conftest.py): the other test's fleet is load of the
# kind their bounds allow for (tests/netutil.py). Together: the whole suite.
TIMELESS := tests/controller tests/calibration tests/lab tests/integration tests/protocol \
            tests/test_cli_help.py tests/test_cli_edges.py tests/test_layers.py \
            tests/test_suite_groups.py tests/test_bench_goals.py
unit: native
	$(BIN)/pytest -n 2 --durations=10 $(TIMELESS)
	$(BIN)/pytest -n 2 --dist loadgroup --durations=10 $(foreach t,$(TIMELESS),--ignore=$(t))

# The checks and the core's build side by side (two cores), then the tests, on the build.
test: $(STAMP)
	@$(MAKE) --no-print-directory -j2 lint typecheck native
	@$(MAKE) --no-print-directory unit

# Every benchmark and one JSON summary on stdout, nothing else there (bench/__main__.py: its
# goals table and progress go to stderr); BENCH_ARGS=--quick for a smoke run.
BENCH_ARGS ?=
bench: native
	@$(BIN)/python -m bench $(BENCH_ARGS)

# Run tests many times, optionally beside CPU-bound load, and report every failure with its
# output (tools/stress.py): make stress TESTS=tests/hil N=20 LOAD=1
TESTS ?= tests
N     ?= 5
LOAD  ?= 0
stress: $(STAMP)
	$(BIN)/python -m tools.stress $(TESTS) -n $(N) --load $(LOAD)

clean:
	rm -rf $(VENV) .mypy_cache .pytest_cache .ruff_cache .hypothesis build/native build/native-plant
