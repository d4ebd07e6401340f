"""``muscle-ros replay BAG``: publish a bag's JointState messages as ``ros2 bag play`` would.

What it is for: driving the node (or anything else) from a recording without
the ros2 CLI. The bag is read by :mod:`muscle_ros.io.bags` (rosbag2 directory
with sqlite3 or MCAP storage, or a bare ``.mcap``/``.db3`` file), the timing is
:class:`muscle_ros.playback.Playback`'s; this module only makes the node and
its publishers:

* the messages go out as recorded (the CDR bytes, header stamps unchanged) on
  the bag's topic name (``--ros-args -r /joint_states:=/other`` remaps it), with
  the QoS the recorded publisher offered when the bag says (reliability,
  durability, depth), else reliable depth 10 -- as ``ros2 bag play`` does;
* with ``--clock``, ``rosgraph_msgs/Clock`` on ``/clock`` (best effort, depth 1,
  what rclpy's time source subscribes with) at ``--clock-rate`` Hz: nodes run
  with ``use_sim_time:=true`` then follow the bag's time.

At the end it waits (at most :data:`ACKED_WAIT_SEC`) until reliable
subscribers have acknowledged every message, so the last ones are not lost
when the process exits. Ctrl-C or SIGTERM stops it between two messages; exit 0. A bag that cannot be
used is one line on stderr naming the file and the problem, exit 1.
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
import time

__all__ = ["add_arguments", "replay_main", "run_replay"]

#: Seconds a replay waits at most for a subscriber before its first message (unless
#: ``--no-wait``): published before discovery has matched the node, the bag's first
#: messages would go nowhere.
WAIT_SUBSCRIBER_SEC = 30.0
#: Seconds the end waits at most for reliable subscribers to acknowledge every message.
ACKED_WAIT_SEC = 5.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="rosbag2 directory (metadata.yaml + .db3 or .mcap), or a "
                               ".mcap / .db3 file")
    p.add_argument("--topic", default="joint_states",
                   help="JointState topic of the bag (default joint_states; /joint_states "
                        "matches too)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1.0)")
    p.add_argument("--loop", action="store_true", help="play again from the start, until "
                                                       "Ctrl-C")
    p.add_argument("--start", type=float, default=0.0,
                   help="begin this many seconds after the bag's first message (default 0)")
    p.add_argument("--duration", type=float, default=None,
                   help="play this many seconds of bag time (default: to the end)")
    p.add_argument("--clock", action="store_true",
                   help="publish the bag's time on /clock (for use_sim_time:=true)")
    p.add_argument("--clock-rate", type=float, default=40.0,
                   help="Hz of wall time of /clock with --clock (default 40, as ros2 bag "
                        "play --clock)")
    p.add_argument("--wait-for-subscriber", action="store_true", default=True,
                   help=f"start only once something subscribes to the topic, at most "
                        f"{WAIT_SUBSCRIBER_SEC:.0f} s (the default)")
    p.add_argument("--no-wait", dest="wait_for_subscriber", action="store_false",
                   help="start at once, subscribed or not (the first messages may be lost "
                        "while discovery runs)")
    p.add_argument("--quiet", action="store_true", help="no summary line")


def _qos(offered):
    """The rclpy QoS to publish with: the recorded publisher's when the bag has it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if offered:
        q = offered[0]
        rel = ReliabilityPolicy.BEST_EFFORT if q.reliability.name == "BEST_EFFORT" \
            else ReliabilityPolicy.RELIABLE
        dur = DurabilityPolicy.TRANSIENT_LOCAL if q.durability.name == "TRANSIENT_LOCAL" \
            else DurabilityPolicy.VOLATILE
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(int(q.depth), 1),
                          reliability=rel, durability=dur)
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def run_replay(bag_path, topic: str = "joint_states", rate: float = 1.0, loop: bool = False,
               start: float = 0.0, duration: float | None = None, clock: bool = False,
               clock_rate: float = 40.0, wait_for_subscriber: bool = True, ros_args=None,
               stop=None, stream=None):
    """Publish the bag (see the module doc); returns the
    :class:`~muscle_ros.playback.PlaybackStats`. ``stop``: a ``threading.Event``
    that ends the playback when set. Raises BagError, ValueError."""
    import rclpy
    from rclpy.context import Context
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from ..io.bags import JointStateBag
    from ..playback import Playback
    from .middleware import use_bundled_profile

    stop = stop or threading.Event()
    with JointStateBag(bag_path, topic) as bag:
        player = Playback(bag, rate=rate, start=start, duration=duration, loop=loop,
                          clock_rate=clock_rate if clock else 0.0)
        use_bundled_profile()
        ctx = Context()
        rclpy.init(args=["muscle_replay"] + list(ros_args or []), context=ctx,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = None
        try:
            node = rclpy.create_node("muscle_replay", context=ctx)
            pub = node.create_publisher(JointState, bag.topic, _qos(bag.offered_qos))
            clock_pub = node.create_publisher(
                Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)) \
                if clock else None

            def publish_clock(t_ns: int) -> None:
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
                clock_pub.publish(msg)
            if wait_for_subscriber:
                end = time.monotonic() + WAIT_SUBSCRIBER_SEC
                while pub.get_subscription_count() == 0 and not stop.is_set() \
                        and time.monotonic() < end:
                    time.sleep(0.02)
            stats = player.run(pub.publish, publish_clock if clock else None, stop.is_set)
            # a reliable subscriber may still be repairing the last messages: leaving
            # now would lose them (what ros2 bag play's --wait-for-all-acked is for)
            pub.wait_for_all_acked(Duration(seconds=ACKED_WAIT_SEC))
            if stream is not None:
                stream.write(f"replayed {stats.published} messages of {bag.path} "
                             f"({bag.topic}, {stats.passes} pass(es)"
                             f"{', ' + str(stats.clock_ticks) + ' /clock' if clock else ''})\n")
            return stats
        finally:
            if node is not None:
                node.destroy_node()
            ctx.try_shutdown()


def replay_main(args) -> int:
    """``muscle-ros replay`` from parsed ``args`` (:func:`add_arguments`)."""
    from ..io.bags import BagError
    stop = threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            previous[s] = signal.signal(s, lambda *_: stop.set())
    try:
        run_replay(args.bag, topic=args.topic, rate=args.rate, loop=args.loop,
                   start=args.start, duration=args.duration, clock=args.clock,
                   clock_rate=args.clock_rate, wait_for_subscriber=args.wait_for_subscriber,
                   ros_args=getattr(args, "ros_args", None),
                   stop=stop, stream=None if args.quiet else sys.stdout)
    except BagError as exc:
        print(f"muscle-ros replay: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"muscle-ros replay: {args.bag}: {exc}", file=sys.stderr)
        return 1
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    return 0
