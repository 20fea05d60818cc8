"""The predictor as a lifecycle node, its diagnostics naming, QoS overrides and run-time
parameters (issue 24, defects 4-6 and the parameter descriptors)."""
import threading
import time

import pytest

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from test_predictor_node import _connected_inputs, _position, _run, _speed  # noqa: E402

OK, WARN, ERROR = b'\x00', b'\x01', b'\x02'


class NodeSpinner:
    """The predictor node in its own executor, as ``main`` runs it: the transitions in a
    worker thread, so that a blocking configure leaves the parameter services and timers."""

    def __init__(self, ros, node):
        from fst_ros.ros.executor import TransitionsInAThreadExecutor
        self.node = node
        self.executor = TransitionsInAThreadExecutor(node._transitions, context=ros.ctx)
        self.executor.add_node(node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stop.is_set() and self.node.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()


def _call(ros, client, request, timeout=10.0):
    assert client.wait_for_service(timeout_sec=timeout)
    future = client.call_async(request)
    assert ros.wait_for(future.done, timeout=timeout)
    return future.result()


def _transition(ros, label):
    from lifecycle_msgs.srv import ChangeState
    if not hasattr(ros, 'change_state'):
        ros.change_state = ros.client.create_client(ChangeState, '/fst_predictor/change_state')
    req = ChangeState.Request()
    req.transition.label = label
    return _call(ros, ros.change_state, req, timeout=30).success


def _state(ros):
    from lifecycle_msgs.srv import GetState
    if not hasattr(ros, 'get_state'):
        ros.get_state = ros.client.create_client(GetState, '/fst_predictor/get_state')
    return _call(ros, ros.get_state, GetState.Request()).current_state.label


def _feed(ros, ps, pp, samples):
    for stamp, v, x in samples:
        ps.publish(_speed(stamp, v))
        time.sleep(0.004)
        pp.publish(_position(stamp, x))
        time.sleep(0.004)


def test_lifecycle_transitions_over_the_services(ros, small_table_file, tmp_path, monkeypatch):
    """autostart:=false: the node waits unconfigured; configure builds the table while the
    parameter service answers and /diagnostics says 'starting'; activate -> outputs;
    deactivate -> none; cleanup closes the bag; a second configure on the same bag fails
    (FAILURE, the node stays unconfigured); shutdown finalizes it."""
    from rcl_interfaces.srv import GetParameters

    from fst_ros.bag import BagReader
    from fst_ros.ros import predictor
    release = threading.Event()
    real_load = predictor.load_table

    def slow_load(params, track, vehicle, *, progress=None, **kwargs):
        progress(3, 10)                     # what a table build reports, then it "builds"
        assert release.wait(timeout=30)
        return real_load(params, track, vehicle, progress=progress, **kwargs)

    monkeypatch.setattr(predictor, 'load_table', slow_load)
    bag = tmp_path / 'rec'
    node = predictor.PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('autostart', value=False), Parameter('record_bag', value=str(bag)),
        Parameter('diagnostics_period_s', value=0.1),
        Parameter('input_reliability', value='reliable')])
    spinner = NodeSpinner(ros, node)
    try:
        diags = ros.collect(DiagnosticArray, '/diagnostics')
        forces = ros.collect(WrenchStamped, 'contact_force')
        assert _state(ros) == 'unconfigured' and node.engine is None
        from lifecycle_msgs.srv import ChangeState
        ros.change_state = ros.client.create_client(ChangeState, '/fst_predictor/change_state')
        assert ros.change_state.wait_for_service(timeout_sec=10)
        req = ChangeState.Request()
        req.transition.label = 'configure'
        configuring = ros.change_state.call_async(req)

        def starting():
            return [s for a in diags for s in a.status
                    if s.message == 'starting: building the harmonic table: 3/10 speeds']
        assert ros.wait_for(starting, timeout=10)
        st = starting()[-1]
        assert st.name == '/fst_predictor: table' and st.level == WARN
        assert st.hardware_id == '/fst_predictor'
        # the parameter service answers while configure is still building
        get = ros.client.create_client(GetParameters, '/fst_predictor/get_parameters')
        answer = _call(ros, get, GetParameters.Request(names=['table_file']), timeout=5)
        assert answer.values[0].string_value == str(small_table_file)
        assert not configuring.done()
        release.set()
        assert ros.wait_for(configuring.done, timeout=30) and configuring.result().success
        assert _state(ros) == 'inactive'
        ps = ros.client.create_publisher(TwistStamped, 'speed', 10)
        pp = ros.client.create_publisher(PointStamped, 'position', 10)
        assert ps.get_subscription_count() == 0            # inactive: no subscriptions yet
        assert _transition(ros, 'activate') and _state(ros) == 'active'
        assert ros.wait_for(lambda: ps.get_subscription_count() and pp.get_subscription_count())
        assert ros.wait_for(lambda: ros.client.count_publishers('contact_force'))
        time.sleep(0.3)
        samples = _run(n=10)
        _feed(ros, ps, pp, samples)
        assert ros.wait_for(lambda: len(forces) == 10)
        assert ros.wait_for(lambda: any(s.name == '/fst_predictor: inputs'
                                        for a in diags for s in a.status))
        assert _transition(ros, 'deactivate') and _state(ros) == 'inactive'
        assert ros.wait_for(lambda: ps.get_subscription_count() == 0)
        _feed(ros, ps, pp, [(t + 10 ** 9, v, x) for t, v, x in samples])
        time.sleep(0.5)
        assert len(forces) == 10                           # nothing while inactive
        assert _transition(ros, 'cleanup') and _state(ros) == 'unconfigured'
        reader = BagReader(bag)
        assert reader.recovered.complete                   # closed at cleanup
        assert {t.name: t.message_count for t in reader.topics()}['/contact_force'] == 10
        release.set()
        assert not _transition(ros, 'configure')           # the bag is never overwritten
        assert _state(ros) == 'unconfigured'
        assert 'exists and is not empty' in str(node.configure_error)
        assert _transition(ros, 'shutdown') and _state(ros) == 'finalized'
        assert node.finalized
    finally:
        release.set()
        spinner.close()


def test_positions_held_at_deactivate_and_destroy_are_answered(ros, small_table_file,
                                                              tmp_path):
    """A position waiting for its speed (reorder_timeout_s) when the node is deactivated is
    published before the outputs go inactive; one held at destroy is still recorded."""
    from fst_ros.bag import BagReader
    from fst_ros.ros.predictor import PredictorNode
    bag = tmp_path / 'rec'
    node = PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('reorder_timeout_s', value=10.0), Parameter('record_bag', value=str(bag)),
        Parameter('input_reliability', value='reliable')])
    spinner = NodeSpinner(ros, node)
    try:
        forces = ros.collect(WrenchStamped, 'contact_force')
        ps, pp = _connected_inputs(ros)
        (t0, v, x0), (t1, _, x1), (t2, _, x2) = _run(n=3)
        ps.publish(_speed(t0, v))
        time.sleep(0.05)
        pp.publish(_position(t1, x1))          # no speed at or after t1 comes: held
        assert ros.wait_for(lambda: node.engine is not None and len(node.engine.held) == 1)
        time.sleep(0.3)
        assert forces == []
        assert _transition(ros, 'deactivate')
        assert ros.wait_for(lambda: len(forces) == 1)
        assert forces[0].header.stamp.sec * 10 ** 9 + forces[0].header.stamp.nanosec == t1
        assert _transition(ros, 'activate')
        assert ros.wait_for(lambda: pp.get_subscription_count())
        time.sleep(0.3)
        pp.publish(_position(t2, x2))
        assert ros.wait_for(lambda: len(node.engine.held) == 1)
    finally:
        spinner.close()                        # destroy_node: the held one is recorded
    stamps = [m.log_time_ns for m in BagReader(bag).messages(['/contact_force'])]
    assert len(stamps) == 2


def test_qos_overrides_set_the_input_subscriptions(ros, small_table_file):
    """qos_overrides.<topic>.subscription.reliability wins over input_reliability (the alias
    that sets every input); the subscriptions in the graph have it; read-only parameters."""
    from rclpy.qos import HistoryPolicy, ReliabilityPolicy

    from fst_ros.ros.predictor import PredictorNode
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file)),
        Parameter('input_reliability', value='best_effort'),
        Parameter('qos_overrides./speed.subscription.reliability', value='reliable'),
        Parameter('qos_overrides./speed.subscription.depth', value=7)]))

    def subscription(topic):
        infos = [i for i in ros.client.get_subscriptions_info_by_topic(topic)
                 if i.node_name == 'fst_predictor']
        return infos[0].qos_profile if infos else None

    assert ros.wait_for(lambda: subscription('/speed') and subscription('/position'))
    assert subscription('/speed').reliability == ReliabilityPolicy.RELIABLE
    assert subscription('/position').reliability == ReliabilityPolicy.BEST_EFFORT
    assert node.input_qos['speed'].depth == 7
    assert node.input_qos['speed'].history == HistoryPolicy.KEEP_LAST
    assert node.describe_parameter('qos_overrides./speed.subscription.reliability').read_only
    assert node.get_parameter('qos_overrides./position.subscription.reliability').value == \
        'best_effort'


def test_two_namespaces_give_distinct_status_names_and_hardware_ids(ros, small_table_file):
    from fst_ros.ros.predictor import PredictorNode
    for ns, extra in (('/train1', [Parameter('hardware_id', value='car 7')]), ('/train2', [])):
        ros.add(PredictorNode(context=ros.ctx, namespace=ns, parameter_overrides=[
            Parameter('table_file', value=str(small_table_file)),
            Parameter('diagnostics_period_s', value=0.1), *extra]))
    diags = ros.collect(DiagnosticArray, '/diagnostics')

    def seen():
        return {(s.name, s.hardware_id) for a in diags for s in a.status
                if s.name.endswith(': inputs')}
    assert ros.wait_for(lambda: len(seen()) == 2)
    assert seen() == {('/train1/fst_predictor: inputs', 'car 7'),
                      ('/train2/fst_predictor: inputs', '/train2/fst_predictor')}


def test_runtime_thresholds_and_descriptors(ros, small_table_file):
    """The monitoring thresholds are settable (range-checked) over the parameter service; the
    engine takes them; a new diagnostics_period_s re-creates the timer; everything else is
    read-only; choices are in additional_constraints, physical ranges in the descriptors."""
    from rclpy.parameter_client import AsyncParameterClient

    from fst_ros.ros.predictor import PredictorNode
    node = ros.add(PredictorNode(context=ros.ctx, parameter_overrides=[
        Parameter('table_file', value=str(small_table_file))]))
    client = AsyncParameterClient(ros.client, '/fst_predictor')
    assert client.wait_for_services(timeout_sec=10)

    def set_(*params):
        future = client.set_parameters(list(params))
        assert ros.wait_for(future.done)
        return future.result().results

    ok = set_(Parameter('stale_timeout_s', value=2.5), Parameter('max_position_jump_m', value=1.0),
              Parameter('quasi_steady_tol', value=0.0), Parameter('diagnostics_period_s',
                                                                  value=0.25))
    assert all(r.successful for r in ok), ok
    e = node.engine
    assert e.config.stale_timeout_s == 2.5 and e.speed_in.tolerance == 2_500_000_000
    assert e.config.max_position_jump_m == 1.0
    assert e.solver.config.quasi_steady_tol == float('inf')       # 0 = no check
    assert node._diag_timer.timer_period_ns == 250_000_000
    refused = set_(Parameter('stale_timeout_s', value=-1.0))[0]
    assert not refused.successful and node.engine.config.stale_timeout_s == 2.5
    refused = set_(Parameter('diagnostics_period_s', value=1e6))[0]
    assert not refused.successful and node._diag_timer.timer_period_ns == 250_000_000
    assert not set_(Parameter('track.EI1', value=2e7))[0].successful        # read-only
    assert not set_(Parameter('table_step_kmh', value=2.0))[0].successful   # read-only
    d = node.describe_parameter('input_mode')
    assert d.additional_constraints == 'one of: separate, odometry' and d.read_only
    d = node.describe_parameter('track.EI1')
    assert d.read_only and d.floating_point_range[0].from_value == 0.0
    assert d.floating_point_range[0].to_value == 1e10
    assert not node.describe_parameter('stale_timeout_s').read_only


def test_engine_uses_a_changed_jump_threshold_from_the_next_message(small_table_file):
    from fst_ros.predict.engine import PredictorEngine
    from fst_ros.vehicle.table import HarmonicTable
    engine = PredictorEngine(HarmonicTable.load(small_table_file))
    t0, dt = 10 ** 18, 50_000_000
    engine.on_speed(t0, '', 10.0, t0)
    engine.on_position(t0, '', 0.0, t0)
    engine.on_position(t0 + dt, '', 0.5 + 2.0, t0 + dt)     # 2 m off: under the 5 m default
    assert engine.totals['jumps'] == 0
    engine.set_thresholds(max_position_jump_m=1.0)
    engine.on_position(t0 + 2 * dt, '', 1.0 + 4.0, t0 + 2 * dt)   # 2 m off again
    assert engine.totals['jumps'] == 1
