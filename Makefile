# fst_ros: the two set-up commands (see README.md).
#   make demo   - the main job
#   make test   - the whole test suite (scripts/run_tests.sh: in parallel, then the serial tests)
# Both create or reuse the virtual environment .venv (scripts/bootstrap_env.sh); the tests
# also install the optional extra fst_ros[dask] (requirements/lock-dask.txt).
FST_VENV ?= $(CURDIR)/.venv
export FST_VENV
PY := $(FST_VENV)/bin/python
PYTEST_ARGS ?=

.PHONY: env demo test
env:
	@scripts/bootstrap_env.sh

demo: env
	@$(PY) -m fst_ros.cli.demo

test:
	@FST_EXTRAS=dask scripts/bootstrap_env.sh
	@scripts/run_tests.sh $(PYTEST_ARGS)
