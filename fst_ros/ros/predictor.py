"""The fst_ros predictor node: ``ros2 run fst_ros predictor`` (also the ``predictor`` script).

Subscribes to the train's speed and position (or one odometry topic), predicts the wheel-rail
contact force and the rail displacement under the wheel with the online solver over a
precomputed harmonic table, publishes them, reports /diagnostics and optionally records its
inputs and outputs to a rosbag2 MCAP bag. With ``train_file`` it predicts every wheelset of
the train and publishes each on ``wheelset_<j>/contact_force`` and
``wheelset_<j>/rail_displacement`` too. Topics, frames, QoS and parameters: msg_docs/.
The callbacks only convert messages and call :class:`fst_ros.predict.engine.PredictorEngine`.

A lifecycle node: by default (``autostart`` true) it configures (loads or builds the tables)
and activates (subscribes) itself; with ``-p autostart:=false`` it waits for
``ros2 lifecycle set <node> configure`` and ``activate`` (msg_docs/parameters.md).
"""
from __future__ import annotations

import signal
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.qos_overriding_options import InvalidQosOverridesError, QoSOverridingOptions

from fst_ros.paramset import ParameterError
from fst_ros.msgs import payloads as m
from fst_ros.msgs import topics
from fst_ros.msgs.topics import TOPICS
from fst_ros.bag import BagError
from fst_ros.predict.engine import PredictorEngine, engine_config
from fst_ros.predict.invert import check_invert, load_invert
from fst_ros.predict.roughness import check_profiles, load_roughness
from fst_ros.ros.descriptors import RCLError, StartCancelled, descriptor, one_line, print_help
from fst_ros.ros.executor import TransitionsInAThreadExecutor
from fst_ros.ros.qos import OUTPUT_QOS, input_qos
from fst_ros.ros.recording import RecordingMixin
from fst_ros.predict.engine import WARN
from fst_ros.predict.parameters import (NODE_NAME, RCLPY_PARAMETERS, RUNTIME_PARAMETERS,
                                        load_table, node_parameters, physical,
                                        physical_bounds, physical_parameters, typed_value,
                                        validate_parameters)

#: how often (wall time, s) the recording checks for messages that have waited long enough
BAG_CHECK_PERIOD_S = 0.25
#: what a failed configure or activate can raise: bad parameters or files (one line each)
CONFIGURE_ERRORS = (ParameterError, BagError, ParameterException, NameValidationException,
                    InvalidQosOverridesError, ValueError, RuntimeError)


class PredictorNode(RecordingMixin, LifecycleNodeMixin, Node):
    """rclpy lifecycle node around :class:`PredictorEngine` (see the module docstring).

    Lifecycle (``lifecycle_msgs`` services ``<node>/change_state``, ``<node>/get_state``):

    * **configure**: validates the parameters (one code path with fst-replay), declares them,
      loads or builds the tables (publishing ``starting: building ...`` on /diagnostics with
      the progress meanwhile), creates the output publishers and opens the recording;
    * **activate**: creates the input subscriptions (their QoS: ``input_reliability``, then
      the ``qos_overrides.<topic>.subscription.*`` parameters); outputs and /diagnostics flow;
    * **deactivate**: destroys the subscriptions (no outputs, no /diagnostics);
    * **cleanup**: closes the recording, drops the tables and publishers;
    * **shutdown** (from any state): as deactivate + cleanup.

    A failed configure returns FAILURE (the node stays unconfigured) and logs the one-line
    reason; with ``start`` (the default) and the ``autostart`` parameter true the
    constructor configures and activates at once and raises that reason instead.
    ``main`` (the ``predictor`` executable) builds the node with ``start=False`` and runs the
    autostart transitions in the worker thread of a
    :class:`~fst_ros.ros.executor.TransitionsInAThreadExecutor`, so that the parameter
    services and /diagnostics answer while the tables are built.

    Threads: the transitions run in their own callback group; the input callbacks, the
    timers and the parameter callbacks share the default (mutually exclusive) group; a lock
    guards the engine and the entities the transitions create and destroy.
    """

    def __init__(self, *, start=True, stop=None, **kwargs):
        # every requested override becomes a declared parameter (rclpy's public route to the
        # values of -p and --params-file); configure validates them, then declares each node
        # parameter again with its type, range and descriptor
        Node.__init__(self, NODE_NAME, automatically_declare_parameters_from_overrides=True,
                      **kwargs)
        self._transitions = MutuallyExclusiveCallbackGroup()
        LifecycleNodeMixin.__init__(self, callback_group=self._transitions)
        self._lock = threading.RLock()
        #: set on SIGINT/SIGTERM by ``main``: a start-up build stops at its next progress report
        self.stop = stop if stop is not None else threading.Event()
        self.autostart = self._requested_autostart()
        self.p = self.engine = self.bag = self.table = None
        self.configure_error = None      # why the last configure failed (an exception)
        self.finalized = False           # the shutdown transition ran
        self._active = False
        self._starting = None            # [what, done, total] while configure builds
        self._subs, self._diag_timer, self._bag_timer, self._flush_timer = [], None, None, None
        self._outputs = []                # every output publisher (lifecycle publishers)
        self.input_qos = {}               # input key -> the QoSProfile its subscription got
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS['diagnostics'].name,
                                              OUTPUT_QOS)
        self.sim_time = self.get_parameter('use_sim_time').value
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1),
                          on_clock_change=False), post_callback=self._on_clock_jump)
        if self.sim_time:
            self.create_timer(5.0, self._check_clock,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        if start and self.autostart:
            self.start()

    def _requested_autostart(self):
        """The ``autostart`` override (default true), read before configure."""
        if not self.has_parameter('autostart'):
            return True
        value = self.get_parameter('autostart').value
        if not isinstance(value, bool):
            raise ParameterError(f'parameter autostart must be true or false, got {value!r}')
        return value

    def start(self):
        """Configure, then activate; raises the reason when a transition fails."""
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise self.configure_error or ParameterError('configure failed')
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            raise self.configure_error or ParameterError('activate failed')

    # -- lifecycle transitions -------------------------------------------------------------
    def _failed(self, what, exc):
        self.configure_error = exc
        if not self.autostart:           # autostart: start() raises it (one line, exit 2)
            self.get_logger().error(f'{what} failed: {one_line(exc)}')
        return TransitionCallbackReturn.FAILURE

    def on_configure(self, state):
        """Validate and declare the parameters, load or build the tables, create the
        publishers, open the recording."""
        self.configure_error = None
        try:
            self._configure()
        except StartCancelled:
            self._cleanup()
            return TransitionCallbackReturn.FAILURE
        except CONFIGURE_ERRORS as exc:
            self._cleanup()
            return self._failed('configure', exc)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        """Create the input subscriptions; outputs and /diagnostics flow."""
        try:
            with self._lock:
                self._subscribe()
                self._active = True
                if self._diag_timer is not None:      # the first window: one full period
                    self._diag_timer.reset()
        except CONFIGURE_ERRORS as exc:
            self._unsubscribe()
            return self._failed('activate', exc)
        self.get_logger().info('active: subscribed to ' + ', '.join(
            self.resolve_topic_name(TOPICS[k].name) for k in self.input_qos))
        return super().on_activate(state)

    def on_deactivate(self, state):
        """Destroy the input subscriptions; the positions still held are answered."""
        self._unsubscribe()
        self._release_held()
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        """Close the recording, drop the tables and the publishers."""
        self._cleanup()
        return super().on_cleanup(state)

    def on_shutdown(self, state):
        """Undo everything (from any state); the recording is closed."""
        self._unsubscribe()
        self._cleanup()
        self.finalized = True
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        """An error in a transition: undo everything, back to unconfigured."""
        self._unsubscribe()
        self._cleanup()
        return TransitionCallbackReturn.SUCCESS

    def _configure(self):
        self.p, track, vehicle = self._declare_parameters()
        config = engine_config(self.p)        # a bad layout fails before the table is built
        check_profiles(self.p, config.layout)
        check_invert(self.p)
        self.hardware_id = self.p['hardware_id'] or self.get_fully_qualified_name()
        self._diag_timer = self.create_timer(self.p['diagnostics_period_s'],
                                             self._publish_diagnostics)
        self.table, self.table_path = self._load_table(track, vehicle)
        self.roughness = load_roughness(self.p, config.layout, self.table,
                                        log=self._log('info'))
        self.invert = load_invert(self.p, self.table, live=True, log=self._log('info'),
                                  progress=self._progress('the invert table'))
        engine = PredictorEngine(self.table, config, table_path=self.table_path,
                                 roughness=self.roughness, invert=self.invert,
                                 status_prefix=self.get_fully_qualified_name())
        self.frame = self.p['track_frame']
        self.topics = dict(TOPICS)        # every topic of this node by key, wheelsets too
        pub = self._create_output
        self.pub_force = pub(WrenchStamped, TOPICS['force'].name)
        self.pub_disp = pub(PointStamped, TOPICS['displacement'].name)
        self.pub_wheelsets = []           # (force, displacement) publishers of wheelset j + 1
        if engine.train:
            per = topics.wheelset_topics(self.table.n_wheelsets)
            self.topics.update(per)
            for j in range(1, self.table.n_wheelsets + 1):
                self.pub_wheelsets.append(tuple(
                    pub(cls, per[f'wheelset_{j}/{role}'].name)
                    for cls, role in ((WrenchStamped, 'force'),
                                      (PointStamped, 'displacement'))))
        self.pub_invert = None            # (slab forces, total) publishers with invert on
        if self.invert.state == 'on':
            self.topics.update(topics.INVERT_TOPICS)
            self.pub_invert = tuple(
                pub(cls, topics.INVERT_TOPICS[key].name)
                for cls, key in ((JointState, 'invert/slab_forces'),
                                 (WrenchStamped, 'invert/total_force'),
                                 (JointState, 'invert/slab_forces_relative')))
        self.input_keys = (['odometry'] if self.p['input_mode'] == 'odometry'
                           else ['speed', 'position'])
        if self.p['record_bag']:
            self._open_bag()
            # wall time: a paused /clock flushes too
            self._bag_timer = self.create_timer(BAG_CHECK_PERIOD_S, self.bag.flush_due,
                                                clock=Clock(clock_type=ClockType.STEADY_TIME))
        if self.p['input_mode'] == 'separate' and self.p['reorder_timeout_s'] > 0.0:
            # held positions whose speed did not come within reorder_timeout_s (node clock)
            self._flush_timer = self.create_timer(max(self.p['reorder_timeout_s'] / 4, 0.005),
                                                  self._flush)
        with self._lock:
            self.engine, self._starting = engine, None
        wheelsets = (f'; {self.table.n_wheelsets} wheelsets on wheelset_<j>/* topics'
                     if engine.train else '')
        wheelsets += '; invert on invert/*' if self.pub_invert else ''
        self.get_logger().info(f'ready: {self.table.describe()} (table {self.table_path}); '
                               f'inputs {self.p["input_mode"]}, frame {self.frame!r}'
                               f'{wheelsets}')

    def _create_output(self, cls, name):
        publisher = self.create_lifecycle_publisher(cls, name, OUTPUT_QOS)
        self._outputs.append(publisher)
        return publisher

    def _subscribe(self):
        """Create the input subscriptions: ``input_reliability`` gives the base profile,
        ``qos_overrides.<topic>.subscription.{reliability,history,depth}`` override it per
        topic (rclpy's QoSOverridingOptions, declared read-only by rclpy)."""
        callbacks = {'speed': (TwistStamped, self._on_speed),
                     'position': (PointStamped, self._on_position),
                     'odometry': (Odometry, self._on_odometry)}
        for key in self.input_keys:
            cls, callback = callbacks[key]
            qos = input_qos(self.p['input_reliability'])   # rclpy overrides it in place
            self._subs.append(self.create_subscription(
                cls, TOPICS[key].name, callback, qos, raw=True,
                qos_overriding_options=QoSOverridingOptions.with_default_policies()))
            self.input_qos[key] = qos

    def _unsubscribe(self):
        with self._lock:
            self._active = False
            for sub in self._subs:
                self.destroy_subscription(sub)
            self._subs = []

    def _cleanup(self):
        """Undo configure (safe on a partial one)."""
        with self._lock:
            self._release_held()
            self.close()
            for timer in (self._diag_timer, self._bag_timer, self._flush_timer):
                if timer is not None:
                    self.destroy_timer(timer)
            self._diag_timer = self._bag_timer = self._flush_timer = None
            for publisher in self._outputs:
                self.destroy_lifecycle_publisher(publisher)
            self._outputs = []
            self.engine = self.table = self.bag = None
            self._starting = None

    # -- set-up ---------------------------------------------------------------------------
    def _requested(self):
        """The requested values: every parameter declared now (the overrides, declared
        automatically at construction; after a configure, the validated values)."""
        names = self.list_parameters([], 0).names
        return {name: self.get_parameter(name).value for name in names
                if name not in RCLPY_PARAMETERS}

    def _redeclare(self, name, value, descriptor):
        """Declare ``name`` with its validated value and descriptor; an automatically
        declared override (not read-only) is undeclared first, a parameter a previous
        configure declared read-only is kept (its value cannot have changed)."""
        if self.has_parameter(name):
            if self.describe_parameter(name).read_only:
                return
            self.undeclare_parameter(name)
        self.declare_parameter(name, value, descriptor, ignore_override=True)

    def _declare_parameters(self):
        """Validate what the user asked for (one code path with fst-replay), then declare
        every parameter with its validated value, type and descriptor; returns (values,
        track, vehicle).

        rclpy would refuse an integer literal for a double parameter and ignore unknown
        names; the requested values are therefore read from the automatically declared
        overrides (the ``-p`` arguments and params files rclpy has merged for this node) and
        validated by :func:`fst_ros.predict.parameters.validate_parameters` first.
        """
        resolve = self.resolve_topic_name
        inputs = {'separate': (resolve(TOPICS['speed'].name), resolve(TOPICS['position'].name)),
                  'odometry': (resolve(TOPICS['odometry'].name),)}
        values = validate_parameters(self._requested(), input_topics=inputs)
        for row in node_parameters():
            self._redeclare(row.name, values[row.name],
                            descriptor(row.description, row.unit, row.lower, row.upper,
                                        row.choices, read_only=row.read_only))
        track, vehicle = physical(values)
        for name, value, unit, doc in physical_parameters(track, vehicle):
            bounds = physical_bounds(name) or (None, None)
            self._redeclare(name, value, descriptor(doc, unit, *bounds))
        for name in self.list_parameters(['qos_overrides'], 0).names:
            # declared again, read-only, by rclpy's QoSOverridingOptions at activate
            if not self.describe_parameter(name).read_only:
                self.undeclare_parameter(name)
        return values, track, vehicle

    def _progress(self, what):
        """progress(done, total) logging 'building <what>: done/total speeds' every 2 s and
        keeping the count for the ``starting`` status of /diagnostics."""
        log, state = self.get_logger(), {'t': 0.0}

        def progress(done, total):
            self._still_starting()
            self._starting = [what, int(done), int(total)]
            if time.monotonic() - state['t'] > 2.0 or done == total:
                state['t'] = time.monotonic()
                log.info(f'building {what}: {done}/{total} speeds')
        return progress

    def _still_starting(self):
        """Raise :class:`StartCancelled` on SIGINT/SIGTERM (or a shut-down context) while
        configure builds a table: the build stops at its next progress report."""
        if self.stop.is_set() or not self.context.ok():
            raise StartCancelled('the node is shutting down')

    def _log(self, level):
        """A log function of the node's logger that cancels a start-up after shutdown."""
        emit = getattr(self.get_logger(), level)

        def log(text):
            self._still_starting()
            emit(text)
        return log

    def _load_table(self, track, vehicle):
        return load_table(self.p, track, vehicle, log=self._log('info'), warn=self._log('warning'),
                          progress=self._progress('the harmonic table'))

    def _on_set_parameters(self, params):
        """Validate a run-time change: the monitoring thresholds (RUNTIME_PARAMETERS) are
        range-checked as at start-up (rclpy checks the descriptors' ranges and read_only
        too); use_sim_time cannot be switched (without /clock the node's timers, and so
        /diagnostics, would stop silently)."""
        rows = {r.name: r for r in node_parameters()}
        for p in params:
            if p.name == 'use_sim_time' and p.value != self.sim_time:
                return SetParametersResult(
                    successful=False, reason='use_sim_time is fixed at start-up; restart the '
                    'node with --ros-args -p use_sim_time:=true|false')
            if p.name in RUNTIME_PARAMETERS:
                try:
                    typed_value(rows[p.name], p.value)
                except ParameterError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params):
        """Apply accepted threshold changes: the engine uses them from the next message; a
        new diagnostics_period_s re-creates the /diagnostics timer."""
        changed = {p.name: float(p.value) for p in params if p.name in RUNTIME_PARAMETERS}
        with self._lock:
            if self.p is not None:
                self.p.update(changed)
            if self.engine is not None:
                self.engine.set_thresholds(**{k: v for k, v in changed.items()
                                              if k != 'diagnostics_period_s'})
            if 'diagnostics_period_s' in changed and self._diag_timer is not None:
                self.destroy_timer(self._diag_timer)
                self._diag_timer = self.create_timer(changed['diagnostics_period_s'],
                                                     self._publish_diagnostics)

    # -- time ----------------------------------------------------------------------------
    def _on_clock_jump(self, jump):
        """The ROS clock jumped back (a /clock restart): reset the inputs at once."""
        if jump.delta.nanoseconds < 0:
            with self._lock:
                if self.engine is None:
                    return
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

    def _on_speed(self, raw, info):
        self._on_input('speed', raw, info)

    def _on_position(self, raw, info):
        self._on_input('position', raw, info)

    def _on_odometry(self, raw, info):
        self._on_input('odometry', raw, info)

    def _on_input(self, kind, raw, info):
        with self._lock:
            if not self._active:                 # deactivated while the message waited
                return
            recv = self._now()
            self._record(kind, raw, recv, info.get('source_timestamp'))
            t0 = time.perf_counter()
            for out in self.engine.feed(kind, raw, recv):
                self._publish(out, t0)

    def _flush(self):
        """Publish the held positions that reorder_timeout_s released (the engine's rule)."""
        with self._lock:
            if not self._active:
                return
            t0 = time.perf_counter()
            for out in self.engine.flush(self._now()):
                self._publish(out, t0)

    def _release_held(self):
        """Answer every position still held (deactivate, cleanup, shutdown): published while
        the context is valid, recorded in any case, so no prediction is lost."""
        with self._lock:
            if self.engine is None:
                return
            t0, live = time.perf_counter(), self.context.ok()
            for out in self.engine.flush(None):
                self._publish(out, t0, publish=live)

    def _publish(self, out, t0, publish=True):
        """Publish (unless ``publish`` is false) and record one output."""
        force, disp = m.output_payloads(out, self.frame)
        wheelsets = m.wheelset_payloads(out, self.frame)
        slabs = m.invert_payloads(out, self.frame) if self.pub_invert else None
        relative = m.invert_relative_payload(out, self.frame) if slabs is not None else None
        if publish:
            self.pub_force.publish(force)
            self.pub_disp.publish(disp)
            for (pub_f, pub_d), (f, d) in zip(self.pub_wheelsets, wheelsets):
                pub_f.publish(f)
                pub_d.publish(d)
            if slabs is not None:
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
        """/diagnostics: the engine's statuses while active; while configure builds a table,
        one ``<fqn>: table`` status WARN ``starting: building <table>: done/total speeds``;
        nothing while inactive."""
        with self._lock:
            now = self._now()
            if self.engine is None:
                if self._starting is None:
                    return
                what, done, total = self._starting
                statuses = [(f'{self.get_fully_qualified_name()}: table', WARN,
                             f'starting: building {what}: {done}/{total} speeds',
                             [('state', 'starting'), ('done', str(done)),
                              ('total', str(total))])]
            elif not self._active:
                return
            else:
                statuses = self.engine.diagnostics(now)
            data = m.diagnostics_payload(statuses, now, self.hardware_id)
            self.pub_diag.publish(data)
            if self.engine is not None:
                self._record('diagnostics', data, now)

    def close(self):
        """Finish the bag (summary + metadata.yaml); safe to call twice."""
        with self._lock:
            if self.bag is not None and not self.bag.closed:
                self.bag.close()
                self.get_logger().info(f'bag closed: {self.p["record_bag"]} '
                                       f'({self.bag.message_count} messages)')

    def destroy_node(self):
        """Answer the positions still held, close the bag, then destroy the node."""
        self._release_held()
        self.close()
        return super().destroy_node()


def main(args=None):
    """Entry point: run the node until SIGINT/SIGTERM (or the shutdown transition); returns
    the exit code (2 with one line on stderr when the autostart configure fails)."""
    if args is None:
        args = sys.argv
    if any(a in ('-h', '--help') for a in args[1:]):
        print_help(__doc__)
        return 0
    # SIGINT/SIGTERM set a flag the loop reads (rclpy's handlers shut the context down under a
    # running callback: SIGSEGV in the teardown, seen twice in suite runs); then, in order
    stop = threading.Event()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:                  # malformed --ros-args
        print(f'predictor: {one_line(exc)}', file=sys.stderr)
        return 2
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = executor = None
    try:
        node = PredictorNode(start=False, stop=stop)
        # the transitions (the table build) in a worker thread; the parameter services,
        # timers and inputs in this one, in the single-threaded executor's order
        executor = TransitionsInAThreadExecutor(node._transitions)
        executor.add_node(node)
        failed = []                          # the autostart's exception, raised here
        if node.autostart:
            def autostart():
                timer.cancel()
                try:
                    node.start()
                except Exception as exc:     # noqa: BLE001 - re-raised in the main thread
                    failed.append(exc)
            # on the steady clock: under use_sim_time the ROS clock stands still until the
            # first /clock, and a player waits for the inputs' subscriptions before sending it
            timer = node.create_timer(0.0, autostart, callback_group=node._transitions,
                                      clock=Clock(clock_type=ClockType.STEADY_TIME))
        while rclpy.ok() and not stop.is_set() and not node.finalized and not failed:
            executor.spin_once(timeout_sec=0.2)
        if failed:
            raise failed[0]
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, BagError, ParameterException, NameValidationException,
            InvalidQosOverridesError, RCLError) as exc:
        if stop.is_set() or not rclpy.ok():  # SIGINT/SIGTERM during the start: a clean exit
            return 0
        print(f'predictor: {one_line(exc)}', file=sys.stderr)
        return 2
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=5.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


if __name__ == '__main__':
    sys.exit(main())
