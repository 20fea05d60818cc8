"""The fst_ros predictor node: ``ros2 run fst_ros predictor`` (also the ``predictor`` script).

Subscribes to the train's speed and position (or one odometry topic), predicts the wheel-rail
contact force and the rail displacement under the wheel with the online solver over a
precomputed harmonic table, publishes them, reports /diagnostics and optionally records its
inputs and outputs to a rosbag2 MCAP bag. With ``train_file`` it predicts every wheelset of
the train and publishes each on ``wheelset_<j>/contact_force`` and
``wheelset_<j>/rail_displacement`` too. Topics, frames, QoS and parameters: msg_docs/.
The callbacks only convert messages and call :class:`fst_ros.predict.engine.PredictorEngine`.
"""
from __future__ import annotations

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from fst_ros.paramset import ParameterError
from fst_ros.msgs import payloads as m
from fst_ros.msgs import topics
from fst_ros.msgs.topics import TOPICS, as_offered
from fst_ros.bag import BagError
from fst_ros.predict.engine import PredictorEngine, engine_config
from fst_ros.predict.invert import check_invert, load_invert
from fst_ros.predict.roughness import check_profiles, load_roughness
from fst_ros.ros.qos import OUTPUT_QOS, input_qos
from fst_ros.predict.parameters import (NODE_NAME, load_table, node_parameters, physical,
                                    physical_parameters, validate_parameters)

#: how often (wall time, s) the recording checks for messages that have waited long enough
BAG_CHECK_PERIOD_S = 0.25
#: inputs and predictions reach the disk within ~1 s (the writer's default wait); /diagnostics
#: may wait 10 s, so an idle node (only /diagnostics, at 1 Hz) writes one chunk per 10 s
DIAGNOSTICS_FLUSH_PERIOD_S = 10.0
RCLError = _rclpy.RCLError        #: rcl's errors (malformed --ros-args, invalid names)

def _descriptor(desc, unit, lower=None, upper=None, choices=(), read_only=True):
    text = f'{desc} [{unit}]' if unit and unit != '-' else desc
    if choices:
        text += f' (one of: {", ".join(choices)})'
    d = ParameterDescriptor(description=text, read_only=read_only)
    if lower is not None and isinstance(lower, int) and isinstance(upper, int):
        d.integer_range = [IntegerRange(from_value=lower, to_value=upper, step=1)]
    elif lower is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(lower),
                                                     to_value=float(upper), step=0.0)]
    return d


class PredictorNode(Node):
    """rclpy node around :class:`PredictorEngine` (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.p, track, vehicle = self._declare_parameters()
        config = engine_config(self.p)        # a bad layout fails before the table is built
        check_profiles(self.p, config.layout)
        check_invert(self.p)
        self.table, self.table_path = self._load_table(track, vehicle)
        self.roughness = load_roughness(self.p, config.layout, self.table,
                                        log=self.get_logger().info)
        self.invert = load_invert(self.p, self.table, live=True, log=self.get_logger().info,
                                  progress=self._progress('the invert table'))
        self.engine = PredictorEngine(self.table, config, table_path=self.table_path,
                                      roughness=self.roughness, invert=self.invert)
        self.frame = self.p['track_frame']
        self.pub_force = self.create_publisher(WrenchStamped, TOPICS['force'].name, OUTPUT_QOS)
        self.pub_disp = self.create_publisher(PointStamped, TOPICS['displacement'].name,
                                              OUTPUT_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS['diagnostics'].name,
                                              OUTPUT_QOS)
        self.topics = dict(TOPICS)        # every topic of this node by key, wheelsets too
        self.pub_wheelsets = []           # (force, displacement) publishers of wheelset j + 1
        if self.engine.train:
            per = topics.wheelset_topics(self.table.n_wheelsets)
            self.topics.update(per)
            for j in range(1, self.table.n_wheelsets + 1):
                self.pub_wheelsets.append(tuple(
                    self.create_publisher(cls, per[f'wheelset_{j}/{role}'].name, OUTPUT_QOS)
                    for cls, role in ((WrenchStamped, 'force'),
                                      (PointStamped, 'displacement'))))
        self.pub_invert = None            # (slab forces, total) publishers with invert on
        if self.invert.state == 'on':
            self.topics.update(topics.INVERT_TOPICS)
            self.pub_invert = tuple(
                self.create_publisher(cls, topics.INVERT_TOPICS[key].name, OUTPUT_QOS)
                for cls, key in ((JointState, 'invert/slab_forces'),
                                 (WrenchStamped, 'invert/total_force'),
                                 (JointState, 'invert/slab_forces_relative')))
        qos = input_qos(self.p['input_reliability'])
        self.bag = None
        if self.p['record_bag']:
            self._open_bag(qos)
        if self.p['input_mode'] == 'odometry':
            self.create_subscription(Odometry, TOPICS['odometry'].name, self._on_odometry, qos,
                                     raw=True)
        else:
            self.create_subscription(TwistStamped, TOPICS['speed'].name, self._on_speed, qos,
                                     raw=True)
            self.create_subscription(PointStamped, TOPICS['position'].name, self._on_position,
                                     qos, raw=True)
        self.create_timer(self.p['diagnostics_period_s'], self._publish_diagnostics)
        if self.p['input_mode'] == 'separate' and self.p['reorder_timeout_s'] > 0.0:
            # held positions whose speed did not come within reorder_timeout_s (node clock)
            self.create_timer(max(self.p['reorder_timeout_s'] / 4, 0.005), self._flush)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.bag is not None:                # wall time: a paused /clock flushes too
            self.create_timer(BAG_CHECK_PERIOD_S, self.bag.flush_due, clock=steady)
        self.sim_time = self.get_parameter('use_sim_time').value
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1),
                          on_clock_change=False), post_callback=self._on_clock_jump)
        if self.sim_time:
            self.create_timer(5.0, self._check_clock, clock=steady)
        wheelsets = (f'; {self.table.n_wheelsets} wheelsets on wheelset_<j>/* topics'
                     if self.engine.train else '')
        wheelsets += '; invert on invert/*' if self.pub_invert else ''
        self.get_logger().info(f'ready: {self.table.describe()} (table {self.table_path}); '
                               f'inputs {self.p["input_mode"]}, frame {self.frame!r}'
                               f'{wheelsets}')

    # -- set-up ---------------------------------------------------------------------------
    def _declare_parameters(self):
        """Validate what the user asked for (one code path with fst-replay), then declare
        every parameter with its validated value and type; returns (values, track, vehicle).

        rclpy would refuse an integer literal for a double parameter and ignore unknown
        names; the requested values are therefore read from the node's overrides (the
        ``-p`` arguments and params files rclpy has merged for this node) and validated by
        :func:`fst_ros.predict.parameters.validate_parameters` first.
        """
        requested = {name: p.value for name, p in self._parameter_overrides.items()}
        values = validate_parameters(requested)
        for row in node_parameters():
            self.declare_parameter(row.name, values[row.name],
                                   _descriptor(row.description, row.unit, row.lower,
                                               row.upper, row.choices),
                                   ignore_override=True)
        track, vehicle = physical(values)
        for name, value, unit, doc in physical_parameters(track, vehicle):
            self.declare_parameter(name, value, _descriptor(doc, unit), ignore_override=True)
        return values, track, vehicle

    def _progress(self, what):
        """progress(done, total) logging 'building <what>: done/total speeds' every 2 s."""
        log, state = self.get_logger(), {'t': 0.0}

        def progress(done, total):
            if time.monotonic() - state['t'] > 2.0 or done == total:
                state['t'] = time.monotonic()
                log.info(f'building {what}: {done}/{total} speeds')
        return progress

    def _load_table(self, track, vehicle):
        log = self.get_logger()
        return load_table(self.p, track, vehicle, log=log.info, warn=log.warning,
                          progress=self._progress('the harmonic table'))

    def _open_bag(self, input_qos_profile):
        """Open the recording; the outputs are added now, each input at its first message.

        As rosbag2 records, each topic stores the QoS its publishers offer as the ROS graph
        reports them (``history: unknown``, ``depth: 0``, infinite durations for a default
        publisher) and their type hash (``RIHS01_...``):

        * outputs (``contact_force``, ``rail_displacement``, ``/diagnostics``; with a train
          also every ``wheelset_<j>/contact_force`` and ``wheelset_<j>/rail_displacement``;
          with ``invert.enabled`` ``invert/slab_forces``, ``invert/total_force`` and
          ``invert/slab_forces_relative``):
          this node's
          own publishers, added at open (the graph lists a local publisher at once; should it
          not, the graph's form of the QoS the node publishes with,
          ``as_offered(OUTPUT_QOS)`` of :mod:`fst_ros.msgs.topics`);
        * inputs: every publisher of the topic's type the graph lists when the first message
          is recorded (:meth:`_add_input_topic`), so an input that never delivers a message
          is not in the bag.  If the graph does not list any publisher yet at that first
          message, the topic gets the node's own subscription QoS instead (the only profile
          known to be compatible with the unseen publisher) and a warning is logged.

        The type hash is the publishers' (the first valid one), else that of the installed
        type description (:func:`fst_ros.bag.type_description_hash`).
        """
        from fst_ros.bag import BagWriter
        self.bag = BagWriter(self.p['record_bag'])
        self._bag_inputs = set()                  # input topics added to the bag so far
        self._input_qos_profile = input_qos_profile
        outputs = ['force', 'displacement', 'diagnostics']
        outputs += [key for key in self.topics if key.startswith(('wheelset_', 'invert/'))]
        for key in outputs:
            topic = self.topics[key]
            profiles, type_hash = self._offered(topic, own=True)
            self.bag.add_topic(self.resolve_topic_name(topic.name), topic.type,
                               profiles or as_offered(topics.OUTPUT_QOS), type_hash,
                               flush_period_s=(DIAGNOSTICS_FLUSH_PERIOD_S
                                               if key == 'diagnostics' else None))
        self.get_logger().info(f'recording to {self.p["record_bag"]}')

    def _offered(self, topic, own=False):
        """(QoS profiles, type hash) of the publishers of ``topic`` (a :class:`Topic`) that
        the graph lists now (only this node's if ``own``); the hash falls back to the
        installed type description's."""
        from fst_ros.bag import type_description_hash
        me = (self.get_name(), self.get_namespace())
        infos = [i for i in self.get_publishers_info_by_topic(topic.name)
                 if i.topic_type == topic.type
                 and (not own or (i.node_name, i.node_namespace) == me)]
        hashes = [str(i.topic_type_hash) for i in infos]
        type_hash = next((h for h in hashes if h.startswith('RIHS01_')),
                         type_description_hash(topic.type))
        return [i.qos_profile for i in infos], type_hash

    def _add_input_topic(self, key, name):
        """Add input topic ``key`` (resolved ``name``) to the bag before its first message."""
        profiles, type_hash = self._offered(TOPICS[key])
        if not profiles:
            profiles = self._input_qos_profile
            self.get_logger().warning(f'recording {name}: the graph lists no publisher yet; '
                                      'storing the subscription QoS as its offered QoS')
        self.bag.add_topic(name, TOPICS[key].type, profiles, type_hash)
        self._bag_inputs.add(key)

    # -- time ----------------------------------------------------------------------------
    def _on_set_parameters(self, params):
        """Refuse a runtime switch of use_sim_time: without /clock the node's timers (and so
        /diagnostics) would stop silently."""
        for p in params:
            if p.name == 'use_sim_time' and p.value != self.sim_time:
                return SetParametersResult(
                    successful=False, reason='use_sim_time is fixed at start-up; restart the '
                    'node with --ros-args -p use_sim_time:=true|false')
        return SetParametersResult(successful=True)

    def _on_clock_jump(self, jump):
        """The ROS clock jumped back (a /clock restart): reset the inputs at once."""
        if jump.delta.nanoseconds < 0:
            self.engine.clock_jumped(jump.delta.nanoseconds / 1e9)
            self.get_logger().warning(f'the clock jumped back by '
                                      f'{-jump.delta.nanoseconds / 1e9:.3f} s: inputs reset')

    def _check_clock(self):
        """Under use_sim_time, say so when no /clock has arrived (nothing else would)."""
        if self._now() == 0:
            self.get_logger().warning('use_sim_time is true but no /clock received yet: '
                                      'no /diagnostics and no staleness checks until it comes')

    # -- callbacks: convert, call the engine, publish -------------------------------------
    def _now(self):
        return self.get_clock().now().nanoseconds

    def _record(self, key, data, log_time, publish_time=None):
        if self.bag is None or log_time == 0:     # sim time before the first /clock: drop
            return
        name = self.resolve_topic_name(self.topics[key].name)
        if self.topics[key].direction == 'in' and key not in self._bag_inputs:
            self._add_input_topic(key, name)
        self.bag.write(name, data, log_time, publish_time if publish_time else log_time)

    def _on_speed(self, raw, info):
        self._on_input('speed', raw, info)

    def _on_position(self, raw, info):
        self._on_input('position', raw, info)

    def _on_odometry(self, raw, info):
        self._on_input('odometry', raw, info)

    def _on_input(self, kind, raw, info):
        recv = self._now()
        self._record(kind, raw, recv, info.get('source_timestamp'))
        t0 = time.perf_counter()
        for out in self.engine.feed(kind, raw, recv):
            self._publish(out, t0)

    def _flush(self, final=False):
        """Publish the held positions released by reorder_timeout_s (all if ``final``)."""
        t0 = time.perf_counter()
        for out in self.engine.flush(None if final else self._now()):
            self._publish(out, t0)

    def _publish(self, out, t0):
        force, disp = m.output_payloads(out, self.frame)
        self.pub_force.publish(force)
        self.pub_disp.publish(disp)
        wheelsets = m.wheelset_payloads(out, self.frame)
        for (pub_f, pub_d), (f, d) in zip(self.pub_wheelsets, wheelsets):
            pub_f.publish(f)
            pub_d.publish(d)
        slabs = m.invert_payloads(out, self.frame) if self.pub_invert else None
        if slabs is not None:
            relative = m.invert_relative_payload(out, self.frame)
            self.pub_invert[0].publish(slabs[0])
            self.pub_invert[1].publish(slabs[1])
            self.pub_invert[2].publish(relative)
        self.engine.record_latency(time.perf_counter() - t0)
        if self.bag is not None:
            now = self._now()
            self._record('force', force, now)
            self._record('displacement', disp, now)
            for j, (f, d) in enumerate(wheelsets, start=1):
                self._record(f'wheelset_{j}/force', f, now)
                self._record(f'wheelset_{j}/displacement', d, now)
            if slabs is not None:
                self._record('invert/slab_forces', slabs[0], now)
                self._record('invert/total_force', slabs[1], now)
                self._record('invert/slab_forces_relative', relative, now)

    def _publish_diagnostics(self):
        now = self._now()
        data = m.diagnostics_payload(self.engine.diagnostics(now), now,
                                     f'{NODE_NAME} {self.table.digest()[:12]}')
        self.pub_diag.publish(data)
        self._record('diagnostics', data, now)

    def close(self):
        """Finish the bag (summary + metadata.yaml); safe to call twice."""
        if self.bag is not None and not self.bag.closed:
            self.bag.close()
            self.get_logger().info(f'bag closed: {self.p["record_bag"]} '
                                   f'({self.bag.message_count} messages)')

    def destroy_node(self):
        """Publish the positions still held, close the bag, then destroy the node."""
        if getattr(self, 'engine', None) is not None:
            try:
                self._flush(final=True)
            except Exception:       # noqa: BLE001 - the context may already be shut down
                pass
        self.close()
        return super().destroy_node()


def main(args=None):
    """Entry point: run the node until SIGINT/SIGTERM; returns the exit code."""
    if args is None:
        args = sys.argv
    if any(a in ('-h', '--help') for a in args[1:]):
        _print_help()
        return 0
    try:
        rclpy.init(args=args)
    except RCLError as exc:                  # malformed --ros-args
        print(f'predictor: {_one_line(exc)}', file=sys.stderr)
        return 2
    node = None
    try:
        node = PredictorNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, BagError, ParameterException, NameValidationException,
            RCLError) as exc:
        if not rclpy.ok():                   # SIGINT/SIGTERM shut the context down mid-start
            return 0
        print(f'predictor: {_one_line(exc)}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _one_line(exc):
    """The first line of an exception's message (rcl errors carry a backtrace after it)."""
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def _print_help():
    print('usage: ros2 run fst_ros predictor [--ros-args -p name:=value ...'
          ' --params-file FILE -r topic:=new_topic]\n')
    print(__doc__.strip().split('\n\n')[0])
    print('\nparameters (see msg_docs/parameters.md):')
    for row in node_parameters():
        unit = f' [{row.unit}]' if row.unit and row.unit != '-' else ''
        print(f'  {row.name} (default {row.default!r}){unit}: {row.description}')
    print('  track.* / vehicle.* (train.* with train_file): physical parameters '
          '(config/*_reference.yaml)')
    print('\ntopics: ' + ', '.join(f'{t.name} ({t.type}, {t.direction})' for t in TOPICS.values()))
    print('with train_file, for every wheelset j: ' + ', '.join(
        f'{t.name} ({t.type}, {t.direction})' for t in topics.WHEELSET_TOPICS.values()))
    print('with invert.enabled: ' + ', '.join(
        f'{t.name} ({t.type}, {t.direction})' for t in topics.INVERT_TOPICS.values()))


if __name__ == '__main__':
    sys.exit(main())
