# fsw_cell — `make test` installs what is missing and runs lint + pytest; `make run` runs a weld.
# Everything runs inside .venv (Python 3.12: the ROS 2 Jazzy wheels are cp312 only).

SHELL := /bin/bash
.ONESHELL:
.SHELLFLAGS := -eu -o pipefail -c

VENV := .venv
PY := $(VENV)/bin/python
UV := $(VENV)/bin/uv
SCENARIO ?= linear_weld
VENV_PIP := pip==26.3.1
# The install's side jobs yield the CPU to the kernel compilation, its longest single job.
NICE := nice -n 10

# Network safety (docs/architecture.md): discovery stays on loopback unless the caller says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1

# With a real ROS 2 Jazzy sourced (/opt/ros/jazzy), its rclpy is used instead of the wheels.
ifeq ($(ROS_DISTRO),jazzy)
LOCKS := requirements.lock
VENV_FLAGS := --system-site-packages
INTERFACES :=
else
LOCKS := requirements.lock requirements-ros.lock
VENV_FLAGS :=
# tf2_msgs (the type of /tf and /tf_static) is not among the wheels: built from source into the
# venv (a sourced ROS 2 Jazzy install brings its own).
INTERFACES := $(VENV)/.stamp-tf2-msgs
endif
TF2_MSGS := launch_scripts/ros/interfaces/tf2_msgs

SOURCES := $(shell find fsw_robot_sim fsw_process_model fsw_force_controller launch_scripts \
             config -type f \( -name '*.py' -o -name '*.yaml' -o -name '*.json' -o -name '*.urdf' \
             -o -name '*.xml' \) \
             2>/dev/null) \
           setup.py setup.cfg package.xml

.PHONY: all venv install install-test lint test test-only test-fast test-core docs validate rebaseline regen ts-readers run bench urdf clean help

help:
	@echo 'make test   install (if needed), lint, pytest'
	@echo 'make test-fast  the same without the slow tests (whole scenarios, colcon, live)'
	@echo 'make test-core  the pure tests alone: no rclpy, no Node.js, no lint (~2 min)'
	@echo 'make ts-readers  npm ci of the Foxglove TypeScript readers and client of the tests'
	@echo 'make run    install (if needed), run the linear_weld scenario (SCENARIO=name to change)'
	@echo 'make lint   flake8 (ament settings) + mypy --strict on the pure cores + the layers contract'
	@echo 'make bench  benchmarks, JSON on stdout'
	@echo 'make urdf   regenerate config/urdf/kr500_2mt_fsw.urdf from the robot description'
	@echo 'make validate  the validation table against published figures (docs/validation.md)'
	@echo 'make rebaseline  regenerate the committed artifacts a physics change moves, print by how much'
	@echo 'make regen  every generated, committed artifact in order (CONTRIBUTING.md, "Change recipes")'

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
	"$$py" -m venv --without-pip $(VENV_FLAGS) $(VENV)

# Pinned tool bootstrap: uv resolves and installs the locks in seconds (pip takes a minute).
# The venv is created without pip (its ensurepip costs ~2.5 s): the base interpreter's pip
# installs uv into it when it can (pip >= 22.3, --python), else the venv gets pip first.
$(VENV)/.stamp-uv: $(PY) requirements-bootstrap.txt
	base=$$(sed -n 's/^executable = //p' $(VENV)/pyvenv.cfg)
	pip_args="install -q --disable-pip-version-check --no-compile -r requirements-bootstrap.txt"
	if [ -n "$$base" ] && "$$base" -m pip --python $(PY) --version >/dev/null 2>&1; then
	  "$$base" -m pip --python $(PY) $$pip_args
	else
	  $(PY) -m ensurepip
	  $(PY) -m pip $$pip_args
	fi
	touch $@

$(VENV)/.stamp-deps: $(VENV)/.stamp-uv $(LOCKS) launch_scripts/fsw_cell_env.pth
	# pip too, for the user's own `.venv/bin/pip install` (nothing here needs it).
	$(UV) pip install -q --python $(PY) --no-deps $(foreach f,$(LOCKS),-r $(f)) $(VENV_PIP)
	# Defaults for every Python process of this venv: loopback-only discovery and an ament
	# index that contains the venv (the wheels set neither).
	site=$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
	cp launch_scripts/fsw_cell_env.pth "$$site/fsw_cell_env.pth"
	touch $@

# Bytecode of the dependencies (test folders left out: nothing imports them), so that no process
# compiles them again at every start (this Makefile sets PYTHONDONTWRITEBYTECODE); built beside
# the kernel compilation (install-test).
$(VENV)/.stamp-pyc: $(VENV)/.stamp-deps
	site=$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
	env -u PYTHONDONTWRITEBYTECODE $(NICE) $(PY) -m compileall -q -j0 -x '/(tests?|testing)/' \
	  "$$site" >/dev/null
	touch $@

$(VENV)/.stamp-pkg: $(VENV)/.stamp-deps $(SOURCES)
	$(UV) pip install -q --compile-bytecode --python $(PY) --no-deps --reinstall-package fsw_cell .
	rm -rf build *.egg-info
	touch $@

# The numba kernels into their on-disk cache (.venv/var/cache/numba, set by fsw_cell_env.pth),
# one job per group (launch_scripts/app/warm.py) so that make -j compiles them side by
# side, from the installed copy (-I: what the CLI and the node processes import), so no run or
# live process compiles them (a fresh install pays the compilation here, once). The cache is
# keyed on the content of every kernel module (launch_scripts/common/jit.py): the source tree,
# which pytest imports, shares it with the install of the same sources.
KERNELS := plant kinematics process law deflection records
KERNEL_STAMPS := $(foreach k,$(KERNELS),$(VENV)/.stamp-kernel-$(k))

$(VENV)/.stamp-kernel-%: $(VENV)/.stamp-pkg
	$(PY) -I -m launch_scripts.app.warm --kernel $*
	touch $@

# The robust force controllers of the shipped scenarios into their disk cache
# (.venv/var/cache/fsw_cell/rst), so the first run does not design one (~1.5 s). From the source
# tree: the cache key is the content of the design sources, not their path.
$(VENV)/.stamp-designs: $(VENV)/.stamp-deps $(SOURCES)
	$(NICE) $(PY) -m launch_scripts.app.warm
	touch $@

# The tf2_msgs interface package, built the ROS way (ament_cmake + rosidl generators from the
# wheels) with plain cmake and installed into the venv: its Python module, type-support
# libraries and ament index entry land where the wheels' own messages are, so nothing is needed
# at run time.
$(VENV)/.stamp-tf2-msgs: $(VENV)/.stamp-deps $(TF2_MSGS)/CMakeLists.txt $(TF2_MSGS)/package.xml \
                         $(TF2_MSGS)/msg/TFMessage.msg
	@for tool in cmake make; do
	  if ! command -v $$tool >/dev/null 2>&1; then
	    echo "building tf2_msgs needs $$tool, which is not installed (Debian/Ubuntu:" \
	         '`apt-get install cmake make g++`), or source a ROS 2 Jazzy install' >&2
	    exit 1
	  fi
	done
	for cc in "$${CC:-cc}" "$${CXX:-c++}"; do
	  if ! command -v "$$cc" >/dev/null 2>&1; then
	    echo "building tf2_msgs needs a C and a C++ compiler; '$$cc' is not installed" \
	         '(Debian/Ubuntu: `apt-get install gcc g++`), or source a ROS 2 Jazzy install' >&2
	    exit 1
	  fi
	done
	prefix=$$(cd $(VENV) && pwd)
	build=$$prefix/build/tf2_msgs
	rm -rf "$$build"
	mkdir -p "$$build"
	echo "building tf2_msgs into $(VENV) (cmake, ~10 s; log in $$build)"
	export PATH="$$prefix/bin:$$PATH" AMENT_PREFIX_PATH="$$prefix"
	if ! { $(NICE) cmake -S $(TF2_MSGS) -B "$$build" -DCMAKE_INSTALL_PREFIX="$$prefix" \
	         -DCMAKE_PREFIX_PATH="$$prefix" -DPython3_EXECUTABLE="$$prefix/bin/python" \
	         -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release \
	       && $(NICE) cmake --build "$$build" -j 2 && cmake --install "$$build"; } \
	     >"$$build/build.log" 2>&1; then
	  tail -n 30 "$$build/build.log" >&2
	  echo "tf2_msgs build failed; full log: $$build/build.log" >&2
	  exit 1
	fi
	rm -rf "$$build"
	touch $@

venv: $(PY)
# The package, its kernels (after the package, each its own job), the controller designs and
# the interface packages are built side by side (a kernel's compilation is single-threaded; the
# plant's is the longest, ~10 s). The side jobs (designs, interfaces) are niced.
INSTALL := $(VENV)/.stamp-pkg $(KERNEL_STAMPS) $(VENV)/.stamp-designs $(INTERFACES)
install: $(VENV)/.stamp-deps
	@$(MAKE) --no-print-directory -j4 $(INSTALL)

# The tests' install adds the dependencies' bytecode (~13 s of CPU; pytest starts many
# processes, each of which would compile them again). `make run` leaves the bytecode to its own
# first imports instead.
install-test: $(VENV)/.stamp-deps
	@$(MAKE) --no-print-directory -j5 $(INSTALL) $(VENV)/.stamp-pyc

# Foxglove's TypeScript readers and client (@mcap/core, @foxglove/rosmsg2-serialization,
# @foxglove/ws-protocol with ws), pinned by the committed lock file, installed into
# test/ts_readers/node_modules (git-ignored) for the tests that decode the visualisation topics
# of a bag and of the live view with them. Needs Node.js >= 18 and npm.
TS_READERS := test/ts_readers
$(TS_READERS)/node_modules/.stamp: $(TS_READERS)/package.json $(TS_READERS)/package-lock.json
	@for tool in node npm; do
	  if ! command -v $$tool >/dev/null 2>&1; then
	    echo "the Foxglove reader test needs $$tool (Node.js >= 18; Debian/Ubuntu:" \
	         '`apt-get install nodejs npm`)' >&2
	    exit 1
	  fi
	done
	major=$$(node --version | sed 's/^v\([0-9]*\).*/\1/')
	if [ "$$major" -lt 18 ]; then
	  echo "the Foxglove reader test needs Node.js >= 18, found $$(node --version)" >&2
	  exit 1
	fi
	cd $(TS_READERS) && npm ci --no-audit --no-fund --ignore-scripts --loglevel=error
	touch node_modules/.stamp

ts-readers: $(TS_READERS)/node_modules/.stamp

# The layers contract (setup.cfg [importlinter]; no cache left in the tree).
lint: install
	$(PY) -m flake8 fsw_robot_sim fsw_process_model fsw_force_controller launch_scripts test \
	  bench setup.py .ci
	$(PY) -m mypy
	$(VENV)/bin/lint-imports --no-logo --no-cache

# Every test but the live runs on both cores (pytest-xdist: one ROS domain per worker), then
# the live runs alone: paced to wall clock, they must not share the machine with the others.
# The live phase collects only the files that name the marker (test/conftest.py refuses a live
# test elsewhere), not the whole suite a second time (~10 s of imports).
LIVE_TESTS = $(shell grep -l 'mark\.live' test/test_*.py examples/*/test_*.py)
test-only:
	$(PY) -m pytest -q -n 2 -m 'not live' --durations=15
	$(PY) -m pytest -q -m live --durations=5 $(LIVE_TESTS)

# The generated parts of docs/architecture.md (graph diagram, node and topic tables).
docs: install
	$(PY) -m launch_scripts.graph.docs

# The validation table of docs/validation.md: every case measured on the cell (three direct runs
# of short_weld, ~15-60 s), the table rewritten with the digest of its inputs.
validate: install
	$(PY) -m launch_scripts.app.cli validate --write-docs

# After a change of the physics: the reference bag, the compensated programs, the committed bag
# digests and the generated docs, each compared with what it replaces (the output goes in the
# commit message; launch_scripts/app/rebaseline.py).
rebaseline: install
	$(PY) -m launch_scripts.app.rebaseline

# Every generated, committed artifact, refreshed in the order they depend on each other
# (CONTRIBUTING.md, "Change recipes"), from the source tree: the symbolic dynamics
# (fsw_robot_sim/generated/, from the robot description), the URDF, the Foxglove layout, the
# generated tables of docs/architecture.md, the identified compliance of
# config/deflection_compensator.yaml (launch_scripts/app/refresh_identification.py; the
# compensated programs read it), then `make rebaseline` (reference bag, compensated programs,
# bag digests; its per-topic report), then the validation table last (its digest covers config/
# and the model sources, the artifacts above included); then the install, which ships config/.
# Ends with what it changed. Nothing changes on a current tree.
REGEN_ARTIFACTS := fsw_robot_sim/generated config/urdf/kr500_2mt_fsw.urdf \
                   docs/foxglove_layout.json docs/architecture.md \
                   config/deflection_compensator.yaml bags/short_weld_reference \
                   $(foreach w,short_weld linear_weld circular_weld,config/programs/$(w)_compensated.yaml) \
                   bags/digests.json docs/validation.md
regen: install
	@sums() { find $(REGEN_ARTIFACTS) -type f -not -path '*/__pycache__/*' -print0 | sort -z \
	          | xargs -0 sha256sum; }
	before=$$(sums)
	t0=$$SECONDS
	step() { echo "== make regen: $$1"; t=$$SECONDS; shift; "$$@"; echo "   ($$((SECONDS - t)) s)"; }
	quiet() { "$$@" >/dev/null; }
	step 'symbolic dynamics (fsw_robot_sim/generated/)' $(PY) -m fsw_robot_sim.symbolic
	step 'URDF (config/urdf/kr500_2mt_fsw.urdf)' \
	  $(PY) -m launch_scripts.app.cli urdf -o config/urdf/kr500_2mt_fsw.urdf
	step 'Foxglove layout (docs/foxglove_layout.json)' \
	  $(PY) -m launch_scripts.app.cli layout -o docs/foxglove_layout.json
	step 'graph tables (docs/architecture.md)' $(PY) -m launch_scripts.graph.docs
	step 'identified compliance (config/deflection_compensator.yaml)' \
	  $(PY) -m launch_scripts.app.refresh_identification
	step 'rebaseline (reference bag, compensated programs, bag digests)' \
	  $(PY) -m launch_scripts.app.rebaseline
	step 'validation table (docs/validation.md)' \
	  quiet $(PY) -m launch_scripts.app.cli validate --write-docs --quiet
	step 'install (the installed copy of config/)' $(MAKE) --no-print-directory install
	after=$$(sums)
	changed=$$({ diff <(echo "$$before") <(echo "$$after") || true; } \
	           | sed -n 's/^[<>] [0-9a-f]*  //p' | sort -u)
	echo "== make regen: done in $$((SECONDS - t0)) s; artifacts it changed:"
	echo "$${changed:-  none}" | sed 's/^\([^ ]\)/  \1/'
	echo '== git status --short (the whole tree):'
	git status --short
	echo '== git diff --stat of the artifacts (against HEAD):'
	git diff --stat -- $(REGEN_ARTIFACTS)

# Everything but the whole-scenario, colcon, live and subprocess runs (marked slow): < 1 min.
test-fast: install-test lint ts-readers
	$(PY) -m pytest -q -m 'not slow'

# The core loop: the test files that touch no ROS (test/conftest.py, FSW_CELL_TEST_CORE), not
# the slow ones, on both cores; no lint, no Node.js (the session fails if rclpy got imported).
test-core: install-test
	FSW_CELL_TEST_CORE=1 $(PY) -m pytest -q -n 2 -m 'not slow' test

test: install-test lint ts-readers test-only

# The run writes the bytecode of what it imports into the venv (not done by `make install`).
run: install
	env -u PYTHONDONTWRITEBYTECODE $(VENV)/bin/fsw-cell run $(SCENARIO)

# Every benchmark but bench_compare.py (it needs a second checkout: --baseline).
bench: install $(VENV)/.stamp-pyc
	@for b in bench/bench_*.py; do
	  if [ "$$b" != bench/bench_compare.py ]; then $(PY) $$b; fi
	done

# The shipped URDF, regenerated from the default robot description (a test fails when stale).
urdf: install
	$(VENV)/bin/fsw-cell urdf -o config/urdf/kr500_2mt_fsw.urdf
	$(MAKE) --no-print-directory install

clean:
	rm -rf $(VENV) build install log *.egg-info .pytest_cache .mypy_cache $(TS_READERS)/node_modules
