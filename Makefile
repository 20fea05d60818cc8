# fst_ros: the set-up commands (see README.md).
#   make demo   - the main job
#   make test   - the whole test suite (scripts/run_tests.sh: in parallel, then the serial tests,
#                 then the noble_smoke tests in a second venv with Ubuntu Noble's numpy, scipy,
#                 matplotlib and PyYAML; FST_SKIP_NOBLE=1 skips that phase)
#   make test-noble - that third phase alone (venv FST_NOBLE_VENV, default .venv-noble)
# Both create or reuse the virtual environment .venv (scripts/bootstrap_env.sh); the tests
# also install the optional extra fst_ros[dask] (requirements/lock-dask.txt).
FST_VENV ?= $(CURDIR)/.venv
export FST_VENV
PY := $(FST_VENV)/bin/python
PYTEST_ARGS ?=

FST_NOBLE_VENV ?= $(CURDIR)/.venv-noble
export FST_NOBLE_VENV

.PHONY: env demo test test-noble
env:
	@scripts/bootstrap_env.sh

demo: env
	@$(PY) -m fst_ros.cli.demo

test:
	@FST_EXTRAS=dask scripts/bootstrap_env.sh
	@scripts/run_tests.sh $(PYTEST_ARGS)

test-noble:
	@FST_PHASES=noble scripts/run_tests.sh $(PYTEST_ARGS)
