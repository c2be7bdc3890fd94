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

test: $(STAMP)
	$(ROS_ENV) $(BIN)/python -m pytest

# The fast subset for contributors: unit tests, no DDS, no colcon, no sweeps, no long
# simulations (CONTRIBUTING.md); `make lint` runs flake8, pep257 and mypy alone.
check: $(STAMP)
	$(ROS_ENV) $(BIN)/python -m pytest -m 'not integration and not slow and not linter' -q

lint: $(STAMP)
	$(BIN)/python -m pytest -m linter -q

bench: $(STAMP)
	$(BIN)/python bench/bench_core.py
	$(BIN)/python bench/bench_plant.py
	$(BIN)/python bench/bench_blas.py
	$(ROS_ENV) $(BIN)/python bench/bench_realtime.py --seconds 60
	$(ROS_ENV) $(BIN)/python bench/bench_realtime.py --seconds 60 --recorder
	$(ROS_ENV) $(BIN)/python bench/bench_realtime.py --seconds 60 --recorder --processes plant-apart
	$(ROS_ENV) $(BIN)/python bench/bench_realtime.py --seconds 60 --recorder --processes composed
	$(ROS_ENV) $(BIN)/python bench/bench_lockstep.py --protocol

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
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $@

clean:
	rm -rf $(VENV) build install log *.egg-info .pytest_cache
