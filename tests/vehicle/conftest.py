"""Fixtures for the vehicle tests: reference parameters and a small, quickly built table."""
import pytest

from fst_ros.vehicle.table import build_table, speed_grid


@pytest.fixture(scope='session')
def small_table(track, vehicle):
    """0-90 km/h every 2 km/h, S = 10, every interval checked (one direct solve each)."""
    return build_table(track, vehicle, speed_grid(90 / 3.6, 2 / 3.6), S=10, check_every=1,
                       workers=2)
