# obm: one-command setup, run, test and benchmark.
PY      := .venv/bin/python
STAMP   := .venv/.setup-stamp
LOG     := .venv/setup.log
PKGS    := ros2_ws/src/obm_msgs_py ros2_ws/src/obm_plant ros2_ws/src/obm_estimation ros2_ws/src/obm_control
EDITABLE := $(foreach p,$(PKGS),-e $(p))
SCENARIO ?= config/scenarios/default.yaml

# $(call step,what,command): one line on the terminal, the command's output in $(LOG); on failure
# the last lines of the log and a non-zero exit status.
step = @printf 'setup: %s\n' "$(1)"; ( $(2) ) >>$(LOG) 2>&1 || { \
	printf 'setup: FAILED: %s; last lines of %s:\n' "$(1)" "$(LOG)"; tail -n 40 $(LOG); exit 1; }

.PHONY: setup run run-headless test test-fast test-ros-load bench designs check-designs clean

setup: $(STAMP)

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.py)
	@mkdir -p .venv && : > $(LOG)
	$(call step,virtual environment .venv,test -x $(PY) || python3 -m venv .venv)
	$(call step,pip,$(PY) -m pip install -q --upgrade pip)
	$(call step,dependencies (requirements.txt),$(PY) -m pip install -q -r requirements.txt)
	$(call step,project packages (editable),$(PY) -m pip install -q --no-deps --no-build-isolation $(EDITABLE))
	$(call step,chromium for tests/test_live_browser.py (apt; skipped where it cannot be installed),command -v chromium || { command -v apt-get && { [ "$$(id -u)" = 0 ] && apt-get install -y -q chromium || sudo -n apt-get install -y -q chromium; }; } || echo "no chromium: tests/test_live_browser.py will skip")
	@touch $(STAMP)
	@echo "setup: done (details in $(LOG))"

run: setup
	$(PY) -m obm_control.apps.rig $(SCENARIO)

run-headless: setup
	$(PY) -m obm_control.apps.simulate $(SCENARIO)

# one pytest worker per core and one more (the ROS-graph tests wait on discovery, quiet periods and
# realtime runs: a third worker fills those waits); a file's tests together, the ROS-graph files in two
# groups (tests/conftest.py), so at most two graphs run at once
PYTEST_PAR := -n $(shell echo $$(( $$(nproc) + 1 ))) --dist loadgroup

test: setup
	$(PY) -m pytest -q $(PYTEST_PAR) tests

test-fast: setup      # the inner loop: no ROS graphs, no slow tests (tests/conftest.py markers)
	$(PY) -m pytest -q $(PYTEST_PAR) -m "not ros_graph and not slow" tests

ROS_TESTS := tests/test_ros_graph.py tests/test_replay_bag.py tests/test_rig_intruder.py tests/test_fault_study.py

test-ros-load: setup     # the ROS integration tests with a CPU burner on every core
	$(PY) -m obm_control.apps.under_load -- $(PY) -m pytest -q $(ROS_TESTS)

bench: setup
	$(PY) -m obm_control.bench.suite

designs: setup
	$(PY) -m obm_control.apps.design

check-designs: setup  # re-run the D-K designs; fail if a committed one's mu is > 1 % worse (apps/check_designs.py)
	$(PY) -m obm_control.apps.check_designs

clean:
	rm -rf .venv runs
