"""The test session writes nothing under the user's home: caches and logs go to a scratch dir."""
import os
import subprocess
import sys
from pathlib import Path

from fst_ros.vehicle.cache import cache_dir

SCRATCH = Path(os.environ['FST_ROS_TEST_SCRATCH'])    # set by tests/conftest.py
VARS = ('FST_ROS_CACHE', 'ROS_HOME', 'ROS_LOG_DIR', 'MPLCONFIGDIR', 'XDG_CACHE_HOME',
        'DASK_TEMPORARY_DIRECTORY', 'DASK_CONFIG')


def test_every_cache_and_log_directory_points_into_the_scratch_directory():
    for var in VARS:
        assert Path(os.environ[var]).is_relative_to(SCRATCH), var
    assert cache_dir().is_relative_to(SCRATCH)
    assert not SCRATCH.is_relative_to(Path.home())


def test_subprocesses_inherit_the_scratch_cache():
    code = 'from fst_ros.vehicle.cache import cache_dir; print(cache_dir())'
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert Path(out).is_relative_to(SCRATCH)
