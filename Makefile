# fsw_cell — `make test` installs what is missing and runs lint + pytest; `make run` runs a weld.
# Everything runs inside .venv (Python 3.12: the ROS 2 Jazzy wheels are cp312 only).

SHELL := /bin/bash
.ONESHELL:
.SHELLFLAGS := -eu -o pipefail -c

VENV := .venv
PY := $(VENV)/bin/python
UV := $(VENV)/bin/uv
SCENARIO ?= linear_weld

# Network safety (ROS_NOTES.md): discovery stays on loopback unless the caller says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1

# With a real ROS 2 Jazzy sourced (/opt/ros/jazzy), its rclpy is used instead of the wheels.
ifeq ($(ROS_DISTRO),jazzy)
LOCKS := requirements.lock
VENV_FLAGS := --system-site-packages
else
LOCKS := requirements.lock requirements-ros.lock
VENV_FLAGS :=
endif

SOURCES := $(shell find fsw_robot_sim fsw_process_model fsw_force_controller launch_scripts \
             config -type f \( -name '*.py' -o -name '*.yaml' -o -name '*.json' \) 2>/dev/null) \
           setup.py setup.cfg package.xml

.PHONY: all venv install lint test test-only run bench clean help

help:
	@echo 'make test   install (if needed), lint, pytest'
	@echo 'make run    install (if needed), run the linear_weld scenario (SCENARIO=name to change)'
	@echo 'make lint   flake8 (ament settings) + mypy --strict on the pure cores'
	@echo 'make bench  benchmarks, JSON on stdout'

$(PY):
	@py=""
	if command -v python3.12 >/dev/null 2>&1 && python3.12 -c 'import sys' >/dev/null 2>&1; then
	  py=$$(command -v python3.12)
	else
	  for c in $$HOME/.pyenv/versions/3.12*/bin/python3.12; do
	    if [ -x "$$c" ]; then py="$$c"; fi
	  done
	fi
	if [ -z "$$py" ]; then
	  echo 'No Python 3.12 found: install python3.12 (e.g. `pyenv install 3.12` or the' \
	       'python3.12 package of your distribution) and run make again.' >&2
	  exit 1
	fi
	echo "creating $(VENV) with $$py"
	"$$py" -m venv $(VENV_FLAGS) $(VENV)

# Pinned tool bootstrap: uv resolves and installs the locks in seconds (pip takes a minute).
$(VENV)/.stamp-uv: $(PY) requirements-bootstrap.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-compile -r requirements-bootstrap.txt
	touch $@

$(VENV)/.stamp-deps: $(VENV)/.stamp-uv $(LOCKS) launch_scripts/fsw_cell_env.pth
	$(UV) pip install -q --python $(PY) --no-deps $(foreach f,$(LOCKS),-r $(f))
	# Defaults for every Python process of this venv: loopback-only discovery and an ament
	# index that contains the venv (the wheels set neither).
	site=$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
	cp launch_scripts/fsw_cell_env.pth "$$site/fsw_cell_env.pth"
	touch $@

$(VENV)/.stamp-pkg: $(VENV)/.stamp-deps $(SOURCES)
	$(UV) pip install -q --python $(PY) --no-deps --reinstall-package fsw_cell .
	rm -rf build *.egg-info
	# The plant's numba kernels into their on-disk cache (.venv/var/cache/numba, set by
	# fsw_cell_env.pth), for the installed copy (-I: what the CLI and the node processes
	# import) and the source tree (what pytest imports), so no run, test or live process
	# compiles them (a fresh install pays the compilation here, once). numba keys its cache on
	# the source file's mtime and size: the installed copy gets the source's mtime, so
	# reinstalling an unchanged kernel keeps its cache.
	site=$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
	touch -r fsw_robot_sim/plant_kernel.py "$$site/fsw_robot_sim/plant_kernel.py"
	$(PY) -I -m fsw_robot_sim.plant_kernel
	$(PY) -m fsw_robot_sim.plant_kernel
	touch $@

venv: $(PY)
install: $(VENV)/.stamp-pkg

lint: install
	$(PY) -m flake8 fsw_robot_sim fsw_process_model fsw_force_controller launch_scripts test \
	  bench setup.py
	$(PY) -m mypy

test-only:
	$(PY) -m pytest -q

test: install lint test-only

run: install
	$(VENV)/bin/fsw-cell run $(SCENARIO)

bench: install
	@for b in bench/bench_*.py; do $(PY) $$b; done

clean:
	rm -rf $(VENV) build install log *.egg-info .pytest_cache .mypy_cache
