# obm: one-command setup, run, test and benchmark.
PY      := .venv/bin/python
STAMP   := .venv/.setup-stamp
PKGS    := ros2_ws/src/obm_msgs_py ros2_ws/src/obm_plant ros2_ws/src/obm_estimation ros2_ws/src/obm_control
SCENARIO ?= config/scenarios/default.yaml

.PHONY: setup run run-headless test test-ros-load bench designs clean

setup: $(STAMP)

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.py)
	@test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation $(foreach p,$(PKGS),-e $(p))
	@touch $(STAMP)

run: setup
	$(PY) scripts/run_rig.py $(SCENARIO)

run-headless: setup
	$(PY) scripts/run_rig.py $(SCENARIO)

test: setup
	$(PY) -m pytest -q tests

ROS_TESTS := tests/test_ros_graph.py tests/test_replay_bag.py tests/test_rig_intruder.py tests/test_fault_study.py

test-ros-load: setup     # the ROS integration tests with a CPU burner on every core
	$(PY) scripts/under_load.py -- $(PY) -m pytest -q $(ROS_TESTS)

bench: setup
	$(PY) scripts/bench.py

designs: setup
	$(PY) scripts/design_controllers.py

clean:
	rm -rf .venv runs
