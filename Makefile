# aicon_ros: one-command set-up on a fresh clone.
#   make test   venv + pinned deps + aicon_msgs + aicon_ros, then ruff and pytest
#   make demo   the same set-up, then the demo run
#   make paper  the same set-up, then the paper's experiments (docs/results.md, docs/results/)
# Every step is keyed on a stamp file, so re-running only redoes what changed.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := test

PYTHON ?= python3.11
VENV := .venv
VENV_ABS := $(abspath $(VENV))
PY := $(VENV)/bin/python
STAMPS := $(VENV)/.stamps
MSG_BUILD := build/aicon_msgs

# ROS environment for everything started from here: the venv is the ROS prefix; discovery
# stays on this machine; a domain id per make invocation (1..100) keeps parallel runs apart.
# Override on the command line if needed: make demo ROS_DOMAIN_ID=42
export AMENT_PREFIX_PATH := $(VENV_ABS)
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
ROS_DOMAIN_ID := $(shell echo $$(( $$$$ % 100 + 1 )))
export ROS_DOMAIN_ID
unexport ROS_LOCALHOST_ONLY ROS_STATIC_PEERS

MSG_SOURCES := msg_defs/CMakeLists.txt msg_defs/package.xml $(wildcard msg_defs/msg/*.msg) \
	msg_defs/cmake/wheel_include_dirs.cmake
TF2_SOURCES := $(wildcard msg_defs/tf2_msgs/*) $(wildcard msg_defs/tf2_msgs/msg/*.msg) \
	msg_defs/cmake/wheel_include_dirs.cmake
PKG_SOURCES := setup.py setup.cfg package.xml resource/aicon_ros \
	$(shell find aicon_ros sim_node config launch -type f \
	    -not -name '*.pyc' -not -path '*/__pycache__/*' 2>/dev/null)

# Run a command, then remove the Fast DDS shm files that it left behind; fails as it failed.
define with_shm_cleanup
	start=$$(date +%s); status=0; $(1) || status=$$?; \
	$(PY) -m aicon_ros.rosutil clean-shm $$start || true; (exit $$status)
endef

.PHONY: all setup test lint pytest demo bench paper generalisation clean stress-test
all: test

setup: $(STAMPS)/precompiled

$(STAMPS)/venv:
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON) (Python 3.11)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	mkdir -p $(STAMPS)
	touch $@

$(STAMPS)/requirements: requirements.txt constraints.txt $(STAMPS)/venv
	$(PY) -m pip install --disable-pip-version-check -q -r requirements.txt -c constraints.txt
	touch $@

# An interface package (source dir $(1), build dir $(2)): plain CMake into the venv prefix
# (colcon does the same on a real ROS install).
define build_interfaces
	@for tool in cmake c++; do command -v $$tool >/dev/null \
	    || { echo "need $$tool (apt-get install cmake g++)"; exit 1; }; done
	mkdir -p $(2); gen=$$(command -v ninja >/dev/null && echo Ninja || echo "Unix Makefiles"); \
	cmake -S $(1) -B $(2) -G "$$gen" -Wno-dev \
	    -DCMAKE_INSTALL_PREFIX=$(VENV_ABS) -DPython3_EXECUTABLE=$(VENV_ABS)/bin/python \
	    -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF > $(2).configure.log 2>&1 \
	    || { cat $(2).configure.log; exit 1; }
	cmake --build $(2) --parallel 2 > $(2).build.log 2>&1 \
	    || { tail -50 $(2).build.log; exit 1; }
	cmake --install $(2) > $(2).install.log
endef

$(STAMPS)/msgs: $(MSG_SOURCES) $(STAMPS)/requirements
	$(call build_interfaces,msg_defs,$(MSG_BUILD))
	touch $@

# tf2_msgs/msg/TFMessage (/tf, /tf_static) only where no tf2_msgs is installed (the wheels have
# none); one without our marker file is the system's and always wins.
TF2_CHECK := import importlib.util as u, os, sys; s = u.find_spec("tf2_msgs"); \
	sys.exit(0 if s is None or os.path.exists(os.path.join(sys.prefix, "share", "tf2_msgs", \
	"aicon_ros_fallback")) else 1)
$(STAMPS)/tf2_msgs: $(TF2_SOURCES) $(STAMPS)/requirements
	@if $(PY) -c '$(TF2_CHECK)'; then \
	    echo "tf2_msgs: none installed (or ours): building msg_defs/tf2_msgs"; \
	    $(MAKE) --no-print-directory _tf2_build; \
	else echo "tf2_msgs: the installed one is used"; fi
	touch $@

.PHONY: _tf2_build
_tf2_build:
	$(call build_interfaces,msg_defs/tf2_msgs,build/tf2_msgs)

# The venv is the ROS prefix, for hand use too: `source .venv/bin/activate` alone must do (like
# `source install/setup.bash`). The activate script prepends the venv to AMENT_PREFIX_PATH (for
# CMake and other non-Python tools); a .pth does the same in every venv Python process, so the
# console scripts also work when called by path without activating.
$(STAMPS)/rosprefix: $(STAMPS)/venv Makefile
	grep -q '# aicon_ros: the venv is the ROS prefix' $(VENV)/bin/activate || { \
	    echo '# aicon_ros: the venv is the ROS prefix'; \
	    echo 'case ":$${AMENT_PREFIX_PATH:-}:" in *":$$VIRTUAL_ENV:"*) ;; *)'; \
	    echo '    export AMENT_PREFIX_PATH="$$VIRTUAL_ENV$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH}" ;; esac'; \
	} >> $(VENV)/bin/activate
	site=$$($(PY) -c 'import sysconfig; print(sysconfig.get_path("purelib"))'); \
	echo 'import os, sys; _p = os.environ.get("AMENT_PREFIX_PATH", ""); sys.prefix in _p.split(os.pathsep) or os.environ.__setitem__("AMENT_PREFIX_PATH", os.pathsep.join(filter(None, (sys.prefix, _p))))' > $$site/aicon_ros_prefix.pth
	touch $@

# Non-editable install: editable installs skip data_files, and the ament index needs them.
# Stale build/lib would resurrect deleted modules, hence its removal first.
# ROS-style executables: pip puts console scripts into .venv/bin; lib/aicon_ros/ gets links to
# them, the place where `ros2 run` / launch_ros look on a real install.
$(STAMPS)/package: $(PKG_SOURCES) $(wildcard msg_defs/msg/*.msg) $(STAMPS)/msgs \
	$(STAMPS)/tf2_msgs $(STAMPS)/rosprefix
	rm -rf build/lib build/bdist.* aicon_ros.egg-info
	$(PY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation \
	    --force-reinstall .
	$(PY) -c 'import os, importlib.metadata as md; \
	    d = os.path.join("$(VENV_ABS)", "lib", "aicon_ros"); os.makedirs(d, exist_ok=True); \
	    [os.remove(os.path.join(d, f)) for f in os.listdir(d)]; \
	    [os.symlink(os.path.join("..", "..", "bin", e.name), os.path.join(d, e.name)) \
	     for e in md.distribution("aicon_ros").entry_points if e.group == "console_scripts"]'
	touch $@

# aicon_node's step compiled at install time (JAX's persistent cache under
# .venv/share/aicon_ros/jax_cache); a node seeds its own cache from it, so a first start does
# not compile. Keys hash model, options and JAX version: a change is a miss, never a wrong hit.
# Default: the base model (≈ 10 s); PRECOMPILE_MODELS="" compiles every config/models file
# (≈ 2-3 min on 2 cores). PRECOMPILE_CONTRIBUTIONS: models also compiled with contributions on
# (the demo's aicon_node).
PRECOMPILE_MODELS ?= base
PRECOMPILE_CONTRIBUTIONS ?= base
$(STAMPS)/precompiled: $(STAMPS)/package
	$(PY) -m aicon_ros.tools.precompile $(PRECOMPILE_MODELS) \
	    --contributions $(PRECOMPILE_CONTRIBUTIONS)
	touch $@

lint: $(STAMPS)/requirements
	$(VENV)/bin/ruff check --output-format concise .

# AICON_REQUIRE_ROS: ROS fixtures fail instead of skipping when rclpy is missing;
# AICON_REQUIRE_MUJOCO: the MuJoCo tests fail instead of skipping without MuJoCo or EGL.
# TEST_XLA_FLAGS: what test/rosenv.py sets for every test (LLVM -O0, half the compile time);
# base precompiled with it too, so the tests' nodes start from the cache.
TEST_XLA_FLAGS := --xla_backend_optimization_level=0
# PYTEST_WORKERS: pytest-xdist worker processes (each file runs whole in one worker, so module
# fixtures are built once; each worker has its own ROS_DOMAIN_ID). 0: one process.
PYTEST_WORKERS ?= 2
# PYTEST_ARGS: extra pytest options, e.g. PYTEST_ARGS="--durations=30".
PYTEST_ARGS ?=
PYTEST_PARALLEL := $(if $(filter 0,$(PYTEST_WORKERS)),,-n $(PYTEST_WORKERS) --dist loadfile)
pytest: $(STAMPS)/precompiled
	XLA_FLAGS="$(TEST_XLA_FLAGS)" $(PY) -m aicon_ros.tools.precompile --add base
	export AICON_REQUIRE_ROS=1 AICON_REQUIRE_MUJOCO=1; $(call with_shm_cleanup,$(VENV)/bin/pytest -q $(PYTEST_PARALLEL) $(PYTEST_ARGS) test/)

test: lint pytest

# The tests that start ROS processes, STRESS_N times in a row (default 10) with STRESS_LOAD
# busy-looping processes beside them (default: one per core), then the failure count. Each
# pass is one pytest run; its failures are listed. Example: make stress-test STRESS_N=3
STRESS_N ?= 10
STRESS_LOAD ?= $(shell nproc)
STRESS_TESTS ?= test/test_graph.py test/test_graph_diagnosis.py test/test_bag_graph.py \
	test/test_bag_ros.py test/test_aicon_node_ros.py test/test_sim_node.py \
	test/test_replay_determinism.py test/test_topic_tool.py test/test_rosutil.py \
	test/test_baseline_controllers.py test/test_setup_shell.py test/test_markers.py \
	test/test_vision.py test/test_survival.py test/test_node_tools.py test/test_mujoco_graph.py
stress-test: $(STAMPS)/package
	@XLA_FLAGS="$(TEST_XLA_FLAGS)" $(PY) -m aicon_ros.tools.precompile --add base
	@export AICON_REQUIRE_ROS=1 AICON_REQUIRE_MUJOCO=1; log=$$(mktemp -d)/stress; loads=(); \
	for i in $$(seq $(STRESS_LOAD)); do $(PY) -c 'while True: pass' & loads+=($$!); done; \
	trap 'kill $${loads[*]} 2>/dev/null || true' EXIT; \
	fails=0; tests=0; \
	for i in $$(seq $(STRESS_N)); do \
	    start=$$(date +%s); status=0; \
	    $(VENV)/bin/pytest -q -p no:cacheprovider -rf $(STRESS_TESTS) > $$log.$$i 2>&1 || status=$$?; \
	    $(PY) -m aicon_ros.rosutil clean-shm $$start || true; \
	    n=$$(grep -c '^FAILED\|^ERROR' $$log.$$i || true); tests=$$((tests + n)); \
	    if [ $$status -ne 0 ]; then fails=$$((fails + 1)); fi; \
	    echo "stress pass $$i/$(STRESS_N): $$(tail -1 $$log.$$i)"; \
	    grep '^FAILED\|^ERROR' $$log.$$i || true; \
	done; \
	echo "stress-test: $$fails of $(STRESS_N) passes failed ($$tests failed tests) under" \
	    "$(STRESS_LOAD) busy processes; logs $$log.*"; \
	[ $$fails -eq 0 ]

# The demo: one lock-step episode of the whole graph (sim_node <-> aicon_node, recorded) on the
# base scenario, with the per-regularity contributions in the plot; prints where the bag and
# the plot are. Options: make demo DEMO_ARGS="...".
DEMO_ARGS ?= base --contributions
demo: $(STAMPS)/package
	@$(call with_shm_cleanup,$(VENV)/bin/aicon-run $(DEMO_ARGS))

.PHONY: demo-roundtrip
DEMO_MSG := {header: {frame_id: base_link}, measurements: [{object_id: 0, visible: true, bearing: 0.25, visual_angle: 0.1, bearing_rate: -0.01}]}
demo-roundtrip: $(STAMPS)/package
	@echo "publishing aicon_msgs/VisualMeasurementArray on /demo/visual_measurements" \
	    "(ROS_DOMAIN_ID=$(ROS_DOMAIN_ID), localhost only); a second process echoes it:"
	@$(VENV)/bin/aicon-topic pub /demo/visual_measurements \
	    aicon_msgs/msg/VisualMeasurementArray '$(DEMO_MSG)' --rate 10 --times 100 > /dev/null & \
	pub=$$!; status=0; \
	$(VENV)/bin/aicon-topic echo /demo/visual_measurements --count 2 || status=$$?; \
	kill -INT $$pub 2>/dev/null || true; wait $$pub 2>/dev/null || true; exit $$status

# The paper's empirical section (aicon-experiment paper): baseline comparison, uncertainty
# landscapes, generalisation suite; writes docs/results.md and docs/results/. Options:
# make paper PAPER_ARGS="--trials 20".
PAPER_ARGS ?=
paper: $(STAMPS)/package
	$(VENV)/bin/aicon-experiment paper $(PAPER_ARGS)

# Out of sample (issue 32): the evaluation split of drawn worlds (15 per family, 20 episode seeds
# each) and the shipped suite at 100 episode seeds from 100 (none used by the tests or sweeps),
# judged by the shipped criteria; writes docs/generalisation/ (the scenario files of the worlds
# stay in results/generalisation/, rebuilt from the split's generator seed). Report only: never
# choose a knob by looking at it. Options: make generalisation GEN_ARGS="--per-family 5".
GEN_ARGS ?=
GEN_OUT := results/generalisation
# Exit status 1 of either command is a verdict (some world or scenario misses), reported, not an
# error; an error leaves no page to copy, so cp fails.
generalisation: $(STAMPS)/package
	rm -rf $(GEN_OUT)/worlds-eval.md $(GEN_OUT)/worlds-eval.json $(GEN_OUT)/suite
	$(VENV)/bin/aicon-experiment random --split eval --out $(GEN_OUT) $(GEN_ARGS) || [ $$? -eq 1 ]
	$(VENV)/bin/aicon-experiment scenarios --seeds 100 --first-seed 100 --out $(GEN_OUT)/suite \
	    || [ $$? -eq 1 ]
	mkdir -p docs/generalisation
	cp $(GEN_OUT)/worlds-eval.md $(GEN_OUT)/worlds-eval.json docs/generalisation/
	for f in scenarios.md scenarios.json scenarios.png; do \
	    cp $(GEN_OUT)/suite/$$f docs/generalisation/suite-100-$$f; done

# Every benchmark under benchmarks/ (each prints its figures and also runs alone), one after the
# other; benchmarks/report.py writes their headline figures, targets, the date and the machine
# to docs/benchmarks.md. Options: make bench BENCH_ARGS="--only bench_core bench_graph".
BENCH_ARGS ?=
bench: $(STAMPS)/package
	@$(call with_shm_cleanup,$(PY) benchmarks/report.py $(BENCH_ARGS))

clean:
	rm -rf $(VENV) build install log aicon_ros.egg-info
	find . -name __pycache__ -type d -not -path './.git/*' -prune -exec rm -rf {} +
