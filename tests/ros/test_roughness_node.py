"""The predictor node with a rough layout over real DDS: the published contact force is the
total (static + parametric + roughness), /diagnostics reports the roughness status; a bad
``roughness_file`` stops the installed executable with exit code 2 and one line.

The layout of tests/conftest.py (:func:`write_rough_layout`: section 'R' 0-400 m, joint 3 m,
60 m FRA class 5 profile from chainage 100 m) with the small half-vehicle tables; the caches
are the session's scratch directory (tests/conftest.py).
"""
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from fst_ros.predict.engine import PredictorEngine, engine_config  # noqa: E402
from fst_ros.predict.parameters import validate_parameters  # noqa: E402
from fst_ros.roughness.response import roughness_response  # noqa: E402
from fst_ros.roughness.table import RoughnessTable  # noqa: E402
from fst_ros.vehicle.table import HarmonicTable  # noqa: E402

T0 = 1_700_000_000 * 10 ** 9
V = 11.7                    # m/s, on the rough stretch


def _samples(n=60, v=V, x0=120.0, dt=0.02):
    return [(T0 + int(k * dt * 1e9), v, x0 + v * k * dt) for k in range(n)]


def _publish(ros, samples):
    ps = ros.client.create_publisher(TwistStamped, 'speed', 10)
    pp = ros.client.create_publisher(PointStamped, 'position', 10)
    assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count())
    assert ros.wait_for(lambda: ros.client.count_publishers('contact_force'))
    time.sleep(0.3)
    for stamp, v, x in samples:
        s = TwistStamped()
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(stamp, 10 ** 9)
        s.header.frame_id = 'track'
        s.twist.linear.x = v
        ps.publish(s)
        time.sleep(0.004)
        p = PointStamped()
        p.header = s.header
        p.point.x = x
        pp.publish(p)
        time.sleep(0.004)


def test_node_publishes_the_total_with_the_roughness_part(ros, tmp_path, rough_layout,
                                                         small_table_file,
                                                         small_roughness_table_file):
    """contact_force = the smooth-rail prediction (the engine without roughness, bit for bit
    the no-roughness node) + the offline roughness part, within 1.5 % of its rms (the
    engine's measured error, tests/predict/test_roughness_engine.py); /diagnostics: the
    roughness status ('on', included 'R') and the prediction's parts. Measured: max error /
    rms 9.7e-3 (rms 1.18 kN; the roughness part up to 3.5 kN) at 42.1 km/h, x1 = 120-134 m."""
    from fst_ros.ros.predictor import PredictorNode
    layout, prof = rough_layout(tmp_path)
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('layout_file', value=str(layout)),
        Parameter('roughness.table_file', value=str(small_roughness_table_file)),
        Parameter('input_reliability', value='reliable')]))
    assert node.roughness.state == 'on'
    forces = ros.collect(WrenchStamped, 'contact_force')
    diags = ros.collect(DiagnosticArray, '/diagnostics')
    samples = _samples()
    _publish(ros, samples)
    assert ros.wait_for(lambda: len(forces) == len(samples))
    table = HarmonicTable.load(small_table_file)
    params = validate_parameters({'layout_file': str(layout), 'roughness.enabled': False})
    smooth = PredictorEngine(table, engine_config(params))
    ref = []
    for stamp, v, x in samples:
        smooth.on_speed(stamp, 'track', v, stamp)
        ref.append(smooth.on_position(stamp, 'track', x, stamp).force)
    xs = np.array([x for _, _, x in samples])
    off = roughness_response(table.track, table.vehicle, V, prof, x=xs, joint=3.0,
                             table=RoughnessTable.load(small_roughness_table_file),
                             parametric=False)
    part = np.array([-f.wrench.force.z for f in forces]) - np.array(ref)
    rms = float(off.dynamic_rms()[0])
    err = np.abs(part - off.force[0]).max() / rms
    print(f'node: roughness part err/rms {err:.2e}, rms {rms:.0f} N, '
          f'part up to {np.abs(part).max():.0f} N')
    assert rms > 500.0 and np.abs(part).max() > rms and err < 0.015

    def status(name):
        found = [s for a in diags for s in a.status if s.name == name]
        return found[-1] if found else None
    assert ros.wait_for(lambda: status('/fst_predictor: roughness') is not None, timeout=5)
    rough = status('/fst_predictor: roughness')
    vals = {kv.key: kv.value for kv in rough.values}
    assert vals['state'] == 'on' and 'section(s) R' in rough.message
    assert vals['table'] == str(small_roughness_table_file)
    assert 'source_R' in vals and float(vals['memory_MB']) > 0.1
    pred = {kv.key: kv.value for kv in status('/fst_predictor: prediction').values}
    assert pred['parts'].startswith('static + parametric')


@pytest.mark.parametrize('csv, text', [
    (None, 'no such file'),
    ('chainage_m,roughness_m\n0,1e-5\n0.05,abc\n', "'abc' is not a number")])
def test_installed_node_refuses_a_bad_roughness_file(csv, text, tmp_path, rough_layout,
                                                     small_table_file, ros_domain_id):
    """A missing or unreadable roughness_file: exit code 2, one line naming the file."""
    layout, _ = rough_layout(tmp_path, csv=csv or 'chainage_m,roughness_m\n0,0\n')
    if csv is None:
        (tmp_path / 'rail_R.csv').unlink()
    args = [str(Path(sys.executable).with_name('predictor')), '--ros-args',
            '-p', f'table_file:={small_table_file}', '-p', f'layout_file:={layout}']
    out = subprocess.run(args, capture_output=True, text=True, timeout=60,
                         env=dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id)))
    err = [line for line in out.stderr.strip().splitlines() if not line.startswith('[')]
    assert out.returncode == 2 and len(err) == 1, out.stderr
    assert err[0].startswith('predictor: ') and 'rail_R.csv' in err[0] and text in err[0]
