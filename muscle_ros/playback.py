"""Playing a bag's messages with their recorded timing (no ROS).

What it is for: ``muscle-ros replay`` (:mod:`muscle_ros.ros.replay`) hands
:class:`Playback` its publish functions; the timing is decided here, with the
clock and the sleep passed in, so the tests run it on a simulated clock.

Timing is that of ``ros2 bag play``: message ``i`` goes out ``(t_i - t_begin)
/ rate`` seconds of wall time after the start of a pass, where ``t`` is the
receive time the bag recorded (its log time) and ``t_begin`` the start of the
played window; a late message goes out at once (no catching up by skipping).
The window is ``[bag start + start, bag start + start + duration)`` of bag time.
With ``loop`` the window plays again, from its beginning, until stopped. With a
clock rate, the playback time (``t_begin + rate * elapsed wall time``, in ns of
bag time, never past the next message) is handed to ``publish_clock`` at that
many Hz of wall time and once at the start of each pass: what ``ros2 bag play
--clock`` publishes on ``/clock``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

__all__ = ["Playback", "PlaybackStats", "window"]

#: Longest single sleep (s): a stop request is seen at least this often.
MAX_SLEEP_SEC = 0.05


@dataclass
class PlaybackStats:
    published: int = 0       # messages handed to publish
    passes: int = 0          # complete passes over the window
    clock_ticks: int = 0     # clock values handed to publish_clock
    stopped: bool = False    # ended by a stop request


def window(start_ns: int, end_ns: int, start: float = 0.0,
           duration: float | None = None) -> tuple[int, int | None]:
    """``(begin_ns, stop_ns)`` of bag time to play: ``start`` s after the bag's first
    message ``start_ns``, for ``duration`` s (None: to the end; ``stop_ns`` None).
    ``end_ns``: the last message's time. Raises ValueError on a bad value."""
    if not (math.isfinite(start) and start >= 0.0):
        raise ValueError(f"--start must be >= 0 s, got {start}")
    if duration is not None and not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"--duration must be > 0 s, got {duration}")
    begin = int(start_ns) + int(round(start * 1e9))
    if begin > end_ns:
        raise ValueError(f"--start {start:g} s is past the end of the bag "
                         f"({(end_ns - start_ns) * 1e-9:.3f} s long)")
    stop = None if duration is None else begin + int(round(duration * 1e9))
    return begin, stop


class Playback:
    """Plays ``bag`` (anything with ``start_ns``, ``end_ns`` and
    ``messages(start_ns, stop_ns) -> (t_ns, data)``, such as
    :class:`~muscle_ros.io.bags.JointStateBag`).

    rate : playback speed factor (> 0); start, duration : the window (s, see
    :func:`window`); loop : play the window again and again; clock_rate : Hz of
    wall time of the clock values (0: none). now, sleep : the wall clock
    (``time.monotonic``, ``time.sleep`` by default).
    """

    def __init__(self, bag, rate: float = 1.0, start: float = 0.0,
                 duration: float | None = None, loop: bool = False, clock_rate: float = 0.0,
                 now=time.monotonic, sleep=time.sleep):
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"--rate must be > 0, got {rate}")
        if not (math.isfinite(clock_rate) and clock_rate >= 0.0):
            raise ValueError(f"the clock rate must be >= 0 Hz, got {clock_rate}")
        self.bag, self.rate, self.loop = bag, float(rate), bool(loop)
        self.begin_ns, self.stop_ns = window(bag.start_ns, bag.end_ns, start, duration)
        self.clock_period = 1.0 / clock_rate if clock_rate > 0 else 0.0
        self._now, self._sleep = now, sleep

    def run(self, publish, publish_clock=None, should_stop=lambda: False) -> PlaybackStats:
        """Play; ``publish(data)`` per message, ``publish_clock(t_ns)`` per clock value
        (only with a clock rate). Returns when the window has played (each pass,
        with ``loop`` forever) or ``should_stop()`` is true."""
        st = PlaybackStats()
        clock = publish_clock if self.clock_period > 0 else None
        while True:
            wall0 = self._now()
            next_tick = wall0
            played = 0
            for t, data in self.bag.messages(self.begin_ns, self.stop_ns):
                target = wall0 + (t - self.begin_ns) * 1e-9 / self.rate
                while True:
                    if should_stop():
                        st.stopped = True
                        return st
                    cur = self._now()
                    if clock is not None and cur >= next_tick:
                        at = self.begin_ns + int(round((cur - wall0) * self.rate * 1e9))
                        clock(min(at, t))
                        st.clock_ticks += 1
                        next_tick += self.clock_period
                        if next_tick < cur:                  # far behind: no burst
                            next_tick = cur + self.clock_period
                        continue
                    if cur >= target:
                        break
                    wake = target if clock is None else min(target, next_tick)
                    self._sleep(min(wake - cur, MAX_SLEEP_SEC))
                publish(data)
                st.published += 1
                played += 1
            st.passes += 1
            if not self.loop or played == 0 or should_stop():
                st.stopped = should_stop()
                return st
