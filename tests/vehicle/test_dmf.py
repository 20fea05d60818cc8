"""Resonance speeds of the vehicle on the track: n v / L = f."""
from fst_ros.vehicle import dmf


def test_resonance_speeds():
    got = dmf.resonance_speeds([2.0, 15.0], 6.0, 50.0, n_max=2)
    assert [round(v, 6) for v, _, _ in got] == [6.0, 12.0, 45.0]
