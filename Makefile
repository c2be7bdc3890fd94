# Two commands for a new user: `make demo` (the main job) and `make test`.
# Each builds what it needs from nothing: a virtual environment in .venv with the pinned
# dependencies of requirements.txt and this package installed in editable mode.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# ROS traffic stays on this machine and on a domain of its own (docs/testing.md, "Isolation").
ROS_ENV := ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-42}

.PHONY: demo test check lint bench docs venv clean firmware

RIG ?= single_wire
PROFILE ?= robust
PROCESSES ?= composed

demo: $(STAMP)
	$(ROS_ENV) $(BIN)/python -m sma_laguerre_control.cli.demo --rig $(RIG) --profile $(PROFILE) \
		--processes $(PROCESSES)

# Both cores: one xdist worker takes every DDS test in turn (test/conftest.py), the other the
# rest; WORKERS=0 runs everything in this process.
WORKERS ?= 2
XDIST = $(if $(filter 0,$(WORKERS)),,-n $(WORKERS) --dist loadgroup)

test: $(STAMP)
	$(ROS_ENV) $(BIN)/python -m pytest $(XDIST)

# The fast subset for contributors: unit tests, no DDS, no colcon, no sweeps, no long
# simulations (CONTRIBUTING.md); `make lint` runs flake8, pep257 and mypy alone.
check: $(STAMP)
	$(ROS_ENV) $(BIN)/python -m pytest $(XDIST) -m 'not integration and not slow and not linter' -q

lint: $(STAMP)
	$(BIN)/python -m pytest -m linter -q

# Every benchmark prints its figures and writes them as JSON into BENCH_RUNS (a scratch folder,
# emptied first); bench/page.py then writes docs/benchmarks.md from them. The host-speed probe
# (bench_core.py --probe) runs first and last.
BENCH_RUNS := runs/bench
REALTIME := $(ROS_ENV) $(BIN)/python bench/bench_realtime.py --seconds 60

bench: $(STAMP)
	rm -rf $(BENCH_RUNS) && mkdir -p $(BENCH_RUNS)
	$(BIN)/python bench/bench_core.py --probe --json $(BENCH_RUNS)/probe_start.json
	$(BIN)/python bench/bench_core.py --json $(BENCH_RUNS)/core.json
	$(BIN)/python bench/bench_plant.py --json $(BENCH_RUNS)/plant.json
	$(BIN)/python bench/bench_blas.py --json $(BENCH_RUNS)/blas.json
	$(REALTIME) --json $(BENCH_RUNS)/realtime_separate.json
	$(REALTIME) --recorder --json $(BENCH_RUNS)/realtime_separate_recorder.json
	$(REALTIME) --recorder --processes plant-apart --json $(BENCH_RUNS)/realtime_apart_recorder.json
	$(REALTIME) --recorder --processes composed --json $(BENCH_RUNS)/realtime_composed_recorder.json
	$(REALTIME) --rig hand --recorder --json $(BENCH_RUNS)/realtime_hand_separate_recorder.json
	$(REALTIME) --rig hand --recorder --processes plant-apart \
		--json $(BENCH_RUNS)/realtime_hand_apart_recorder.json
	$(ROS_ENV) $(BIN)/python bench/bench_lockstep.py --protocol --hand \
		--json $(BENCH_RUNS)/lockstep.json
	$(BIN)/python bench/bench_core.py --probe --json $(BENCH_RUNS)/probe_end.json
	$(BIN)/python bench/page.py --out docs/benchmarks.md $(BENCH_RUNS)

# docs/parameters.md and the comments of config/*.yaml, from the parameter declarations.
docs: $(STAMP)
	$(BIN)/python tools/docgen.py

# The board's firmware (firmware/README.md): the .hex and its size; needs gcc-avr and avr-libc.
firmware:
	$(MAKE) -C firmware

venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg
	$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 10))' || \
	  { echo 'Python 3.10 or newer is needed (set PYTHON=...)'; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-compile \
	  -r requirements.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $@

clean:
	rm -rf $(VENV) build install log *.egg-info .pytest_cache
