# Entry points of the dock suite. Every target first runs the idempotent set-up
# (scripts/setup.sh: venv, packages, colcon build; a no-op when up to date).
#   make demo    run the main job (./dock demo)
#   make test    the whole test suite with real rclpy + Fast DDS, on TEST_WORKERS pytest-xdist
#                workers (default 2; each in a ROS domain of its own, tests/conftest.py),
#                a test file at a time (its module fixtures built once), in tests/conftest.py's
#                order (the long files first: --no-loadscope-reorder)
#                (PYTEST_ARGS="tests/test_install.py -x" replaces the default "tests")
#   make lint    ruff check, and ruff format --check of the files already formatted
#   make bench   benchmarks/run_all.py
#   make docs    the documentation site (mkdocs.yml, docs/) into site/, strict: a broken
#                link, anchor or API reference fails the build
SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
SETUP := bash $(ROOT)/scripts/setup.sh
ENV := cd $(ROOT) && source scripts/env.sh
LINT_PATHS := $(wildcard $(addprefix $(ROOT)/,ros2_ws/src tests benchmarks docs))
# The whole tree is in `ruff format` style (pyproject.toml [tool.ruff.format]).
FORMAT_PATHS := $(LINT_PATHS)
PYTEST_ARGS ?=
TEST_WORKERS ?= 2

.PHONY: setup demo test lint bench docs

setup:
	@$(SETUP)

demo: setup
	@cd $(ROOT) && ./dock demo

# pytest exit 5 ("no tests collected") counts as a failure.
test: setup
	@$(ENV) && rc=0 && python -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder \
	  $(if $(PYTEST_ARGS),$(PYTEST_ARGS),tests) || rc=$$?; \
	if [ "$$rc" -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; \
	exit "$$rc"

lint: setup
	@$(ENV) && ruff check $(LINT_PATHS) && ruff format --check $(FORMAT_PATHS)

bench: setup
	@$(ENV) && if [ -f benchmarks/run_all.py ]; then python benchmarks/run_all.py; \
	else echo "make bench: benchmarks/run_all.py does not exist yet" >&2; fi

# NO_MKDOCS_2_WARNING: mkdocs-material's end-of-life notice, printed on every build.
docs: setup
	@$(ENV) && NO_MKDOCS_2_WARNING=1 mkdocs build --strict --clean
