"""The compute tests start Dask clusters of their own: whatever their nannies write into this
process's environment is undone after each test (see DaskBackend), so that later tests'
subprocesses inherit the session's environment."""
import os

import pytest


@pytest.fixture(autouse=True)
def restore_environment():
    saved = dict(os.environ)
    yield
    for key in set(os.environ) - set(saved):
        del os.environ[key]
    os.environ.update(saved)
