# platoon_ros: `make demo` and `make test` set up .venv from the pinned requirements on a fresh
# machine, then run the demo or the test suite. Every recipe sources scripts/ros_env.sh, which keeps
# DDS on loopback.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed
ENV := source scripts/ros_env.sh &&
OUT ?= out/demo
# The demo's scenario length (s); empty: the scenario's own (100 s). The tests shorten it.
DURATION ?=
DEMO_DURATION := $(if $(DURATION),--duration $(DURATION))

.PHONY: venv demo test test-extended test-quick bench clean

venv: $(STAMP)

$(STAMP): requirements.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check pip==26.3
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	touch $(STAMP)

# paper_delay offline (the oracle), then through the full ROS graph (12 processes, lockstep) recorded
# into $(OUT)/bag, then the report of that bag ($(OUT)/report/index.html). Each demo replaces the
# last one's outputs: the bag and the run directory (which platoon run wants new) are removed first.
demo: $(STAMP)
	$(ENV) platoon sim paper_delay $(DEMO_DURATION) --json $(OUT)/sim_summary.json --plots $(OUT)/sim_plots
	rm -rf $(OUT)/bag $(OUT)/run
	$(ENV) platoon run paper_delay $(DEMO_DURATION) --json $(OUT)/run_summary.json --plots $(OUT)/run_plots \
		--run-dir $(OUT)/run --record $(OUT)/bag
	$(ENV) platoon report $(OUT)/bag --plots $(OUT)/report --json $(OUT)/report/report.json

# The suite, slow multi-process tests included (CI runs this), on two pytest workers
# (pytest-xdist, --dist loadgroup): the tests marked realtime (a rate-1 play, a paced run) all run
# on one worker, one after another (test/conftest.py), beside the other worker's CPU-bound ones.
# Every test leases its own ROS domain, so the workers' graphs never meet.
# The tests marked extended repeat another test's path (50 vehicles, more scenarios, CPU hogs on
# every core beside the run): `make test-extended`, which CI runs after `make test`.
PYTEST_WORKERS ?= 2
test: $(STAMP)
	$(ENV) python -m pytest -n $(PYTEST_WORKERS) --dist loadgroup -m "not extended"

# One worker: its tests load the machine by design (CPU hogs on every core, 50 vehicles), each
# alone: a hog test beside another worker's 50-vehicle run measured that pair, not the hogs.
test-extended: $(STAMP)
	$(ENV) python -m pytest -p no:xdist -m extended

# The quick loop: everything but the tests marked slow.
test-quick: $(STAMP)
	$(ENV) python -m pytest -n $(PYTEST_WORKERS) --dist loadgroup -m "not slow and not extended"

bench: $(STAMP)
	$(ENV) python bench/bench_sim.py
	$(ENV) python bench/bench_graph.py
	$(ENV) python bench/bench_node_work.py
	$(ENV) python bench/bench_bag.py
	$(ENV) python bench/bench_scale.py

clean:
	rm -rf $(VENV) build install log out .pytest_cache
