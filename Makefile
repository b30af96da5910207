# cipm: two commands do all the set-up on a fresh machine.
#   make demo   the paper's experiment through the four-node ROS pipeline: bags, table, figures
#   make test   ruff, mypy and pytest
# Both create or reuse the virtual environment .venv/ and install the pinned dependencies.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PACKAGES := src/cipm_core src/cipm_msgs_py src/cipm_planner src/cipm_sim_bridge src/cipm_tools src/cipm_bringup

.PHONY: all demo test lint typecheck pytest bench clean venv build walk

all: test

TF2_MSGS := tools/build_tf2_msgs.sh third_party/tf2_msgs/CMakeLists.txt \
	third_party/tf2_msgs/package.xml third_party/tf2_msgs/msg/TFMessage.msg

# tf2_msgs is not on the package index: tools/build_tf2_msgs.sh builds the vendored
# third_party/tf2_msgs into the venv with the pip-installed rosidl tool chain (a few seconds),
# only when `import tf2_msgs.msg` fails (a sourced ROS 2 installation has its own).
$(STAMP): requirements.txt requirements-dev.txt $(foreach p,$(PACKAGES),$(p)/setup.py) $(TF2_MSGS)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements-dev.txt
	bash tools/build_tf2_msgs.sh $(VENV)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation $(foreach p,$(PACKAGES),-e $(p))
	touch $@

venv: $(STAMP)

demo: $(STAMP)
	$(PY) -m cipm_tools.experiment

# colcon workspace build (the layout a ROS 2 user gets), then one walk through the installed
# executables with the project's own runner (no ros2 launch needed).
build: $(STAMP)
	$(VENV)/bin/colcon --log-base build/log build --base-paths src --build-base build --install-base install

walk: build
	$(VENV)/bin/cipm_walk --install-base install --model $(or $(MODEL),cipm) --speed $(or $(SPEED),slow)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

typecheck: $(STAMP)
	$(VENV)/bin/mypy

pytest: $(STAMP)
	$(VENV)/bin/pytest

test: lint typecheck pytest

bench: $(STAMP)
	$(PY) bench/plan_bench.py

clean:
	rm -rf $(VENV) build install log .mypy_cache .pytest_cache .ruff_cache
