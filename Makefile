# The two commands of a fresh machine: `make demo` and `make test`. Both create or reuse .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP_RUN := $(VENV)/.installed-run
STAMP_DEV := $(VENV)/.installed-dev

.PHONY: demo test lint typecheck unit bench campaign clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# --no-compile: Python compiles a module's bytecode when it is first imported, and only those
# (pip compiling every file of every package took 36 of its 56 s here)
$(STAMP_RUN): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --no-compile -e .
	$(BIN)/swarm warm
	touch $@

$(STAMP_DEV): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --no-compile -e '.[dev]'
	# rotorpy, the quadrotor oracle of tests/sim/test_quadrotor.py: its Multirotor needs only
	# numpy and scipy, so it comes without its own dependencies (pandas, gymnasium, cvxopt)
	$(BIN)/python -m pip install --quiet --no-compile --no-deps 'rotorpy==3.0.0'
	# pyrvo (RVO2's ORCA), the peer in tests/agent/test_avoidance_cli.py: its binding needs
	# nothing else (its declared dependencies are a whole simulator, ir-sim)
	$(BIN)/python -m pip install --quiet --no-compile --no-deps 'pyrvo==0.4.3'
	touch $@ $(STAMP_RUN)

demo: $(STAMP_RUN)
	$(BIN)/swarm up

lint: $(STAMP_DEV)
	$(BIN)/ruff check .

typecheck: $(STAMP_DEV)
	$(BIN)/mypy

unit: $(STAMP_DEV)
	$(BIN)/python -m pytest -q -m "not integration"

# The phases (tests/conftest.py): everything judged in sim time on two workers, at nice 19;
# beside it, the tests that run against the wall clock, one at a time at normal priority, so
# that the scheduler gives them a core the moment they want one (their output is printed
# when both are done); last, alone, the file that counts its own late ticks under load
# (SOLO_FILES). The last two name their files (tests/conftest.py's lists, checked by
# tests/test_suite_phases.py), so that they do not collect the whole suite again. First the
# numba kernels, once (swarm warm: 40 s cold, 4 s warm; beside mypy), or every process that
# needs one compiles it at the same time.
REALTIME := \
	tests/agent/test_autopilot_agent.py \
	tests/agent/test_autopilot_ground.py \
	tests/agent/test_late_ticks.py \
	tests/agent/test_mavlink_link.py \
	tests/deploy/test_service_start.py \
	tests/deploy/test_vehicle_router.py \
	tests/integration/test_autopilot_link.py \
	tests/integration/test_drive.py \
	tests/integration/test_geofence.py \
	tests/integration/test_mavlink_up.py \
	tests/integration/test_operator.py \
	tests/integration/test_partition.py \
	tests/integration/test_robustness.py \
	tests/integration/test_shutdown.py \
	tests/integration/test_sitl.py \
	tests/integration/test_stream_qos.py \
	tests/integration/test_supervision.py \
	tests/sim/test_autopilot.py \
	tests/sim/test_autopilot_signing.py
SOLO := tests/integration/test_realtime_health.py tests/integration/test_security.py
test: lint $(STAMP_DEV)
	$(BIN)/swarm warm & warm=$$!; $(BIN)/mypy; typed=$$?; wait $$warm && [ $$typed = 0 ]
	@mkdir -p .test-logs
	nice -n 19 $(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not campaign and not realtime" \
	  & sim_time=$$!; \
	echo "the real-time tests run beside, one at a time: .test-logs/realtime.log"; \
	$(BIN)/python -m pytest -q -p no:cacheprovider -m "realtime and not solo and not campaign" \
	  $(REALTIME) > .test-logs/realtime.log 2>&1; wall=$$?; \
	wait $$sim_time; judged=$$?; \
	echo "--- the real-time tests (.test-logs/realtime.log) ---"; cat .test-logs/realtime.log; \
	[ $$judged = 0 ] && [ $$wall = 0 ]
	$(BIN)/python -m pytest -q -m "solo and not campaign" $(SOLO)

# Repeated runs (N trials, N seeds, chaos, soak) that print their figures: tests/campaign/.
# `make test` runs one short instance of each; these take tens of minutes.
campaign: $(STAMP_DEV)
	$(BIN)/python -m pytest -q -s -m campaign --timeout 7200 tests/campaign

STAMP_BENCH := $(VENV)/.installed-bench
$(STAMP_BENCH): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --no-compile -e '.[dev,bench]'
	touch $@ $(STAMP_DEV) $(STAMP_RUN)

# Benchmarks print figures against peers measured in the same run (not part of `make test`).
bench: $(STAMP_BENCH)
	$(BIN)/python tests/bench/bench_astar.py --all
	@for b in tests/bench/bench_*.py; do [ "$$b" = tests/bench/bench_astar.py ] || $(BIN)/python $$b; done

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache .test-logs
