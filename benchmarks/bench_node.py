"""Benchmark of the predictor node over DDS (issue 5).

Starts the installed `predictor` executable in its own ROS domain, then from this process
publishes speed + position pairs and receives contact_force:
  * end-to-end latency input -> output (median, p99) at 100 Hz inputs;
  * the sustained input rate with no lost output: rates are stepped up, each for 2 s, with
    reliable input QoS (processing capacity) and the default best-effort input QoS.
Ratios are printed side by side against the 2 ms p99 and 2 kHz targets.

``--train`` runs the node with the reference car (``train_file:=config/train_reference.yaml``,
a 0-120 km/h train table built once into the temp directory) and its speed changing at every
sample (braking by 0.02 m/s per pair from 30 m/s, so every update re-solves the coupling of
all four wheelsets), and also measures the latency to the last topic the node publishes for
an input, ``wheelset_4/rail_displacement``.

The node runs with its default ``invert.enabled`` (the force on the invert published with
every output on floating slab), its invert table built at start-up (``invert.build``
``auto``: no update waits on a lazily computed speed; the first start builds it into the
benchmark's cache). ``--invert-ratio`` measures, in one run, only the 100 Hz latency to
``contact_force`` and to ``invert/total_force`` (the last topic of an input) with the invert
on, and to ``contact_force`` with ``invert.enabled:=false``, best-effort inputs.

``--roughness`` runs the (half-vehicle) node with a rough layout: one floating-slab section
0-400 m whose rail has a 60 m FRA class 5 profile (0.5-4 m) from chainage 5 m, so every input
(chainage 0-75 m at 54 km/h) is on the precomputed stretch and its contact_force includes the
roughness part; a small roughness table (6 speeds 20-70 km/h, 16 mu, as tests/conftest.py)
is built once into the temp directory, the node's section cache is a temp directory.
"""
import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _domain():
    for d in range(90, 101):
        s = socket.socket()
        try:
            s.bind(('127.0.0.1', 32768 + d))
            return d, s
        except OSError:
            s.close()
    raise RuntimeError('no free domain id')


def _table(path):
    from fst_ros.track.params import TrackParams
    from fst_ros.vehicle.params import VehicleParams
    from fst_ros.vehicle.table import build_table, speed_grid
    if not path.exists():
        build_table(TrackParams.reference(), VehicleParams.reference(),
                    speed_grid(120 / 3.6, 1 / 3.6), S='auto').save(path)
    return path


TRAIN_FILE = Path(__file__).resolve().parents[1] / 'config' / 'train_reference.yaml'


def _train_table(path):
    from fst_ros.track.params import TrackParams
    from fst_ros.vehicle.params import TrainParams
    from fst_ros.vehicle.table import speed_grid
    from fst_ros.vehicle.train_table import build_train_table
    if not path.exists():
        build_train_table(TrackParams.reference(), TrainParams.from_yaml(TRAIN_FILE),
                          speed_grid(120 / 3.6, 1 / 3.6), S='auto').save(path)
    return path


def _rough(directory):
    """(layout, roughness table) files of the --roughness run, built once into directory."""
    from dataclasses import replace

    from fst_ros.roughness.spectra import generate_profile, spectrum
    from fst_ros.roughness.table import build_roughness_table
    from fst_ros.track.params import TrackParams
    directory.mkdir(exist_ok=True)
    table = directory / 'rough_half.npz'
    if not table.is_file():
        build_roughness_table(TrackParams.reference(), [0.0],
                              speeds=np.array([20, 30, 40, 50, 60, 70]) / 3.6, n_mu=16,
                              lambda_min=0.5, f_max=40.0).save(table)
    prof = generate_profile(spectrum('fra-5'), 60.0, 0.05, lambda_min=0.5, lambda_max=4.0,
                            seed=1)
    replace(prof, x0=5.0, components=None).to_csv(directory / 'rail_R.csv')
    layout = directory / 'layout.yaml'
    layout.write_text('sections:\n  - {name: R, start_m: 0, end_m: 400, joint_m: 3, '
                      'roughness_file: rail_R.csv}\n')
    return layout, table


def _start(domain, table, reliability, train=False, rough=None, invert=True):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    exe = Path(sys.executable).with_name('predictor')
    # the node's invert table (and sections) go to a cache of the benchmark's own
    env['FST_ROS_CACHE'] = str(Path(tempfile.gettempdir()) / 'fst_bench_node_cache')
    extra = ['-p', f'train_file:={TRAIN_FILE}'] if train else []
    if rough is not None:
        env['FST_ROS_CACHE'] = str(rough[1].parent / 'cache')
        extra += ['-p', f'layout_file:={rough[0]}', '-p', f'roughness.table_file:={rough[1]}']
    extra += [] if invert else ['-p', 'invert.enabled:=false']
    return subprocess.Popen([str(exe), '--ros-args', '-p', f'table_file:={table}', '-p',
                             f'input_reliability:={reliability}', *extra, '--log-level',
                             'warn'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


class Client:
    """Publisher of inputs and subscriber of outputs, spun in a background thread."""

    def __init__(self, domain, train=False, invert=False):
        import threading

        import rclpy
        from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        self.rclpy, self.PointStamped, self.TwistStamped = rclpy, PointStamped, TwistStamped
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('bench_client', context=self.ctx)
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        self.ps = self.node.create_publisher(TwistStamped, 'speed', qos)
        self.pp = self.node.create_publisher(PointStamped, 'position', qos)
        self.recv = {}
        self.recv_last = {}
        self.braking = train
        self.node_outputs = 0
        self.rough_included = ''       #: the roughness status's 'included', once not 'none'
        from diagnostic_msgs.msg import DiagnosticArray
        self.node.create_subscription(WrenchStamped, 'contact_force', self._on_force, qos)
        if train:
            self.node.create_subscription(PointStamped, 'wheelset_4/rail_displacement',
                                          self._on_last, qos)
        if invert:
            self.node.create_subscription(WrenchStamped, 'invert/total_force', self._on_last,
                                          qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, qos)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.th = threading.Thread(target=self.ex.spin, daemon=True)
        self.th.start()
        while not (self.ps.get_subscription_count() and
                   self.node.count_publishers('contact_force')):
            time.sleep(0.05)
        time.sleep(0.5)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.endswith(': roughness'):
                vals = {kv.key: kv.value for kv in st.values}
                if vals.get('included', 'none') != 'none':
                    self.rough_included = vals['included']
            for kv in st.values:
                if kv.key == 'outputs':
                    self.node_outputs = int(kv.value)

    def _on_force(self, msg):
        self.recv[msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec] = \
            time.perf_counter()

    def _on_last(self, msg):
        self.recv_last[msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec] = \
            time.perf_counter()

    def run(self, rate, duration, stamp0):
        """Publish pairs at `rate` Hz for `duration` s; returns {stamp: send time}."""
        sent = {}
        n = int(rate * duration)
        s, p = self.TwistStamped(), self.PointStamped()
        s.header.frame_id = p.header.frame_id = 'track'
        t_start = time.perf_counter()
        for k in range(n):
            wait = t_start + k / rate - time.perf_counter()
            if wait > 0:
                time.sleep(wait)          # never busy-wait: the receiving thread needs the GIL
            stamp = stamp0 + k * int(1e9 / rate)
            s.header.stamp.sec, s.header.stamp.nanosec = divmod(stamp, 10 ** 9)
            p.header.stamp = s.header.stamp
            v = max(1.0, 30.0 - 0.02 * k) if self.braking else 15.0
            s.twist.linear.x = v
            p.point.x = 15.0 * k / rate
            self.ps.publish(s)
            sent[stamp] = time.perf_counter()
            self.pp.publish(p)
        time.sleep(2.2)             # the node reports its output count every second
        return sent

    def close(self):
        self.ex.shutdown()
        self.th.join()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rates', type=float, nargs='+',
                        default=[500, 1000, 2000, 3000, 4000, 6000])
    parser.add_argument('--train', action='store_true',
                        help='the reference car, braking (see the module docstring)')
    parser.add_argument('--roughness', action='store_true',
                        help='a rough layout (see the module docstring)')
    parser.add_argument('--invert-ratio', action='store_true',
                        help='latency with the invert on and off (see the module docstring)')
    opts = parser.parse_args()
    rough = _rough(Path(tempfile.gettempdir()) / 'fst_bench_node_rough') if opts.roughness \
        else None
    if opts.train:
        table = _train_table(Path(tempfile.gettempdir()) / 'fst_bench_node_train_table.npz')
    else:
        table = _table(Path(tempfile.gettempdir()) / 'fst_bench_node_table.npz')
    domain, sock = _domain()
    if opts.invert_ratio:
        return _invert_ratio(domain, sock, table, opts.train)
    results = {}
    for reliability in ('reliable', 'best_effort'):
        proc = _start(domain, table, reliability, opts.train, rough)
        client = Client(domain, opts.train)
        try:
            stamp0 = 10 ** 18
            sent = client.run(100.0, 5.0, stamp0)
            lat = np.array([client.recv[s] - t for s, t in sent.items() if s in client.recv])
            if opts.train:
                last = np.array([client.recv_last[s] - t for s, t in sent.items()
                                 if s in client.recv_last])
                print(f'  inputs {reliability}: latency to wheelset_4/rail_displacement '
                      f'(the last output of an input): median {np.median(last) * 1e3:6.3f} '
                      f'ms, p99 {np.percentile(last, 99) * 1e3:6.3f} ms')
            lost = len(sent) - lat.size
            if rough is not None:
                print(f'  inputs {reliability}: roughness part included (/diagnostics): '
                      f'{client.rough_included or "NO"}')
            sustained = 0.0
            per_rate = []
            for i, rate in enumerate(opts.rates):
                client.recv.clear()
                before = client.node_outputs
                sent = client.run(rate, 2.0, stamp0 + (i + 1) * 10 ** 12)
                got = sum(1 for s in sent if s in client.recv)
                done = client.node_outputs - before
                per_rate.append((rate, len(sent), got, done))
                if done == len(sent):
                    sustained = rate
                elif done < 0.9 * len(sent):
                    break
            results[reliability] = (lat, lost, sustained, per_rate)
        finally:
            client.close()
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    echo = subprocess.Popen([sys.executable, str(Path(__file__).with_name('echo_node.py'))],
                            env=env)
    client = Client(domain)
    try:
        sent = client.run(100.0, 5.0, 10 ** 18)
        floor = np.array([client.recv[s] - t for s, t in sent.items() if s in client.recv])
    finally:
        client.close()
        echo.send_signal(signal.SIGINT)
        echo.wait(timeout=30)
    sock.close()
    print(f'latency floor, a bare rclpy echo node in the same set-up: median '
          f'{np.median(floor) * 1e3:6.3f} ms, p99 {np.percentile(floor, 99) * 1e3:6.3f} ms')
    print('end-to-end latency input -> contact_force at 100 Hz (5 s):')
    for rel, (lat, lost, sustained, per_rate) in results.items():
        print(f'  inputs {rel:11s}: median {np.median(lat) * 1e3:6.3f} ms, p99 '
              f'{np.percentile(lat, 99) * 1e3:6.3f} ms (target p99 < 2 ms: '
              f'{np.percentile(lat, 99) * 1e3 / 2.0:.2f} of it; '
              f'{np.percentile(lat, 99) / np.percentile(floor, 99):.2f} x the echo floor), '
              f'lost {lost}')
    print('sustained input rate with no lost output (pairs/s, 2 s per step):')
    for rel, (lat, lost, sustained, per_rate) in results.items():
        steps = ', '.join(f'{r:g} Hz: node {d}/{n}, client got {g}' for r, n, g, d in per_rate)
        print(f'  inputs {rel:11s}: {sustained:g} Hz (target >= 2000 Hz: {sustained / 2000:.2f}x)'
              f'  [{steps}]')
    print('  (node = outputs the node produced, from its /diagnostics; the client shares the 2 '
          'cores and the GIL with its own publishing, so it may miss some)')


def _invert_ratio(domain, sock, table, train):
    """The 100 Hz latency (5 s, best-effort inputs, three alternating rounds) with the invert
    on (to contact_force and to invert/total_force) and off (to contact_force)."""
    lat = {'on': [], 'on, invert/total_force': [], 'off': []}
    for _ in range(3):
        for on in (True, False):
            proc = _start(domain, table, 'best_effort', train, invert=on)
            client = Client(domain, train, invert=on)
            try:
                client.braking = False
                sent = client.run(100.0, 5.0, 10 ** 18)
                key = 'on' if on else 'off'
                lat[key] += [client.recv[s] - t for s, t in sent.items() if s in client.recv]
                if on:
                    lat['on, invert/total_force'] += [client.recv_last[s] - t for s, t in
                                                      sent.items() if s in client.recv_last]
            finally:
                client.close()
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=60)
    sock.close()
    off = np.percentile(lat['off'], 99)
    print('latency at 100 Hz, best-effort inputs, 3 x 5 s per case (same run):')
    for key, vals in lat.items():
        v = np.array(vals) * 1e3
        print(f'  invert {key:>24}: median {np.median(v):6.3f} ms, p99 '
              f'{np.percentile(v, 99):6.3f} ms ({np.percentile(v, 99) / (off * 1e3):.2f}x the p99 '
              f'with the invert off), {v.size} outputs')


if __name__ == '__main__':
    main()
