# The two commands a user needs: `make run` and `make test`.
# Every target sets itself up first; `make setup` is idempotent and cheap once done.
SHELL := /bin/bash
.DEFAULT_GOAL := help

.PHONY: help setup build run test lint unit system quick compat firmware bench lock clean

help:
	@echo "make run     setup if needed, then the paper's Table 3 sweep, one MCAP bag per run,"
	@echo "             under bags/ (sweep options: make run ARGS='--controllers pbsmc --realtime')"
	@echo "make setup   create .venv (ROS 2 Jazzy wheels + deps) and colcon build the workspace,"
	@echo "             with the newest CPython 3.11-3.13 found, or .venv's (make setup PYTHON=python3.12)"
	@echo "make test    setup if needed, then lint, type checks and the whole test suite"
	@echo "make lint    ruff and mypy only"
	@echo "make quick   the unit tests and the system tests on the simulated clock (nothing timed)"
	@echo "make compat  the unit tests and one lockstep sweep: what CI runs on the other CPythons"
	@echo "make firmware  the firmware's C core on this host: its unit tests (ASan, UBSan), cppcheck,"
	@echo "             and the library the host's Python loads (build/firmware/)"
	@echo "make bench   the benchmarks (the machine's bare timer, loop speed and timing, BLAS threads, bag metrics, delay robustness, the reference lead, the rig's reliability, the rig swap, play, batched simulation, the gain search);"
	@echo "             each writes its figures, with the floor measured beside them, to bench/results/<name>.json and .md"
	@echo "make lock    re-pin requirements/lock.txt from requirements/requirements.in"
	@echo "make clean   remove build/, install/, log/ (keeps .venv)"

setup:
	@tools/setup.sh

build: setup

run: setup
	@source env.sh && ros2 run dea_controller sweep --compose $(ARGS)

test: setup
	@tools/test.sh

lint: setup
	@source env.sh && ruff check src testkit test bench tools && ruff format --check src testkit test bench tools && mypy

unit: setup
	@source env.sh && python -m pytest -m "not system"

system: setup
	@source env.sh && python -m pytest -m system

quick: setup
	@source env.sh && python -m pytest -n auto --dist loadscope -m "(not system or lockstep or no_loop) and not wallclock"

compat: setup
	@source env.sh && python -m pytest -n auto --dist loadscope --durations=30 -m "(not system and not wallclock) or compat"

firmware:
	@tools/firmware.sh

bench: setup
	@source env.sh && python bench/timer_floor.py && python bench/loop_bench.py && python bench/blas_threads_bench.py && python bench/bag_metrics_bench.py && python bench/delay_robustness.py && python bench/reference_lead.py && python bench/reliability.py && python bench/rig_swap_bench.py && python bench/play_bench.py && python bench/batch_bench.py && python bench/batch_loop_bench.py && python bench/tuning_bench.py && python bench/composition_bench.py

lock: setup
	@source env.sh && pip install -q -r requirements/requirements.in && python tools/lock.py

clean:
	rm -rf build install log
