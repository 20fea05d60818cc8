"""Real-time bag playback over DDS with /clock, like ``ros2 bag play --clock`` (``fst-replay
BAG --rate R``), to drive a live node running with ``use_sim_time:=true``.

Messages are published as recorded (serialized bytes, each topic with the QoS stored in the
bag) at their recorded receive times scaled by 1/rate; ``/clock`` carries the bag's time
(the recorded log time), published at ``clock_hz`` of wall time and just before every
message, so a sim-time node sees each message after its clock has reached it.
"""
from __future__ import annotations

import sys
import time

from fst_ros.bag import BagError, BagReader
from fst_ros.ros.messages import message_class
from fst_ros.ros.qos import CLOCK_QOS, playback_qos

CLOCK_TOPIC = '/clock'


def play(bag, *, rate=1.0, clock_hz=100.0, topics=None, until_s=None, wait_s=5.0,
         context=None, progress=False):
    """Publish the bag's messages in real time (x rate) with /clock; returns the exit code.

    ``topics`` restricts the played topics; ``until_s`` stops after that much bag time;
    ``wait_s`` is how long to wait for subscribers before starting. Uses ``context`` (an
    initialised rclpy Context) or initialises the default one from the environment.
    """
    import rclpy
    from rosgraph_msgs.msg import Clock
    if not rate > 0:
        print(f'fst-replay: --rate must be > 0, got {rate}', file=sys.stderr)
        return 2
    try:
        reader = BagReader(bag)
    except BagError as exc:
        print(f'fst-replay: {exc}', file=sys.stderr)
        return 2
    own = context is None
    if own:
        rclpy.init()
        context = rclpy.get_default_context()
    node = rclpy.create_node('fst_bag_player', context=context)
    sent = 0
    try:
        infos = {t.name: t for t in reader.topics() if topics is None or t.name in topics}
        pubs = {name: node.create_publisher(message_class(t.type), name,
                                            playback_qos(t.offered_qos_profiles))
                for name, t in infos.items()}
        clock = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and not all(p.get_subscription_count()
                                                      for p in pubs.values()):
            time.sleep(0.05)
        time.sleep(0.2)
        msg_clock = Clock()
        t0_wall, t0_bag = None, None
        next_clock = 0.0
        for msg in reader.messages(list(infos)):
            if t0_bag is None:
                t0_bag, t0_wall = msg.log_time_ns, time.monotonic()
            if until_s is not None and msg.log_time_ns - t0_bag > until_s * 1e9:
                break
            target = t0_wall + (msg.log_time_ns - t0_bag) / 1e9 / rate
            while True:
                now = time.monotonic()
                if now >= next_clock:     # the clock keeps ticking while we wait
                    bag_now = t0_bag + int(min(now - t0_wall, target - t0_wall) * rate * 1e9)
                    msg_clock.clock.sec, msg_clock.clock.nanosec = divmod(bag_now, 10 ** 9)
                    clock.publish(msg_clock)
                    next_clock = now + 1.0 / clock_hz
                if now >= target:
                    break
                time.sleep(min(target - now, next_clock - now, 0.01))
            msg_clock.clock.sec, msg_clock.clock.nanosec = divmod(msg.log_time_ns, 10 ** 9)
            clock.publish(msg_clock)
            pubs[msg.topic].publish(msg.data)
            sent += 1
            if progress and sent % 1000 == 0:
                print(f'played {sent} messages', file=sys.stderr)
        time.sleep(0.5)                   # let reliable publishers deliver the tail
        if progress:
            print(f'played {sent} messages', file=sys.stderr)
        return 0
    except Exception as exc:              # noqa: BLE001 - see below
        # Ctrl-C / SIGINT: rclpy's signal handler shuts the context down, so the next publish
        # raises (RCLError) if KeyboardInterrupt did not come first: stop, like ros2 bag play
        if context.ok():
            raise
        if progress:
            print(f'stopped after {sent} messages ({type(exc).__name__})', file=sys.stderr)
        return 0
    except KeyboardInterrupt:
        if progress:
            print(f'stopped after {sent} messages', file=sys.stderr)
        return 0
    finally:
        node.destroy_node()
        if own:
            rclpy.try_shutdown()
