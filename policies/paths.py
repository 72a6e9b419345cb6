"""Pursuer paths as small immutable values: straight legs (ST), bar-riding spirals (C), plans.

A `PursuitPlan` is what `policies.plan_pursuit` returns: its word ("ST", "C-ST", "ST-C-ST", ...),
its segments in world coordinates and seconds, the value of the game from the start it was planned
for (`tracking_time`, math.inf when the pursuer wins) and how the game ends (`terminal`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Terminal = Literal["bar", "corner", "star", "hidden"]
# Relative amount by which a chord between two spiral nodes may exceed the pursuer's reach: the
# planner spaces the nodes within reach in its normalised frame, and scaling and rotating them
# into the world rounds their chords by a few ulps (3e-13 seen where a node sits at full reach).
REACH_ROUNDING = 1e-9
# "bar": the evader breaks line of sight across the bar at tracking_time (the paper's termination).
# "corner": the evader reaches the corner at R_e / v_e and slips behind the hidden edge (the case
#     Algorithm 2 calls "for T", and the corner escape Algorithm 1 misses).
# "star": the pursuer reaches the star region S* and sees everything forever (pursuer wins).
# "hidden": the evader is not visible at the start; the game is over before it begins.


class _Timed:
    """What every segment derives from its start time t0, duration and position(t)."""

    t0: float
    duration: float

    @property
    def t1(self) -> float:
        """End time, seconds."""
        return self.t0 + self.duration

    @property
    def end(self) -> tuple[float, float]:
        """Position at the end time."""
        return self.position(self.t1)

    def position(self, t: float) -> tuple[float, float]:
        raise NotImplementedError


@dataclass(frozen=True)
class StraightSegment(_Timed):
    """ST: constant velocity `velocity` (world units per second) from `start` at time `t0`."""

    t0: float
    duration: float
    start: tuple[float, float]
    velocity: tuple[float, float]
    kind: Literal["ST"] = "ST"

    def position(self, t: float) -> tuple[float, float]:
        s = t - self.t0
        return (self.start[0] + self.velocity[0] * s, self.start[1] + self.velocity[1] * s)

    def velocity_at(self, t: float) -> tuple[float, float]:
        return self.velocity


def _sinc(x: float) -> float:
    return math.sin(x) / x if x != 0.0 else 1.0


@dataclass(frozen=True)
class SpiralSegment(_Timed):
    """C: the pursuer rides the bar at full speed (eq. (14), corrected), through tabulated nodes.

    The nodes (`times`, `points`) lie on the bar; between two nodes the pursuer runs a circular
    arc at the constant speed `speeds[i]` <= pursuer_speed, starting with heading `headings[i]`
    and turning by `turns[i]` radians (`through` builds them). So `position(t)` is a path the
    pursuer can drive, exactly (no chord of it is longer than pursuer_speed times its duration),
    `velocity_at(t)` is its derivative, and the arcs follow the spiral to third order in the node
    spacing (the heading at each node is the spiral's).
    """

    t0: float
    duration: float
    times: tuple[float, ...]
    points: tuple[tuple[float, float], ...]
    headings: tuple[float, ...]
    turns: tuple[float, ...]
    speeds: tuple[float, ...]
    kind: Literal["C"] = "C"

    @classmethod
    def through(
        cls,
        times: np.ndarray,
        points: np.ndarray,
        node_headings: np.ndarray,
        pursuer_speed: float,
    ) -> SpiralSegment:
        """Arcs through the nodes `points` (n, 2) at `times`, tangent near `node_headings`.

        Each arc's turn is the change of the spiral's heading between its nodes, cut where needed
        so that the arc is no longer than pursuer_speed times its duration: an arc of chord c and
        turn 2x is c / sinc(x) long, and sinc(x) >= 1 - x^2 / 6, so |x| <= sqrt(6 (1 - q)) with
        q = c / (pursuer_speed h) suffices. The nodes must be reachable one from the next
        (q <= 1 up to REACH_ROUNDING; `policies.spirals.ride_spiral` makes them so).
        """
        dt = np.diff(times)
        d = np.diff(points, axis=0)
        chord = np.hypot(d[:, 0], d[:, 1])
        q = chord / (pursuer_speed * dt)
        if np.any(q > 1.0 + REACH_ROUNDING):
            raise ValueError("spiral nodes farther apart than the pursuer runs between them")
        q = np.minimum(q, 1.0)  # a node at full reach, up to rounding: a straight chord
        bend = 0.5 * np.angle(np.exp(1j * np.diff(node_headings)))
        half = np.clip(bend, -np.sqrt(6.0 * (1.0 - q)), np.sqrt(6.0 * (1.0 - q)))
        direction = np.arctan2(d[:, 1], d[:, 0])
        sinc = np.where(half != 0.0, np.sin(half) / np.where(half != 0.0, half, 1.0), 1.0)
        return cls(
            t0=float(times[0]),
            duration=float(times[-1] - times[0]),
            times=tuple(times.tolist()),
            points=tuple(map(tuple, points.tolist())),
            headings=tuple((direction - half).tolist()),
            turns=tuple((2.0 * half).tolist()),
            speeds=tuple((chord / (dt * sinc)).tolist()),
        )

    def _arc(self, t: float) -> tuple[int, float]:
        """The arc that holds time t and the fraction of it run by then."""
        i = min(max(bisect.bisect_right(self.times, t) - 1, 0), len(self.turns) - 1)
        return i, (t - self.times[i]) / (self.times[i + 1] - self.times[i])

    def position(self, t: float) -> tuple[float, float]:
        if len(self.times) < 2:
            return self.points[0]
        i, f = self._arc(t)
        half = 0.5 * self.turns[i] * f
        length = self.speeds[i] * (t - self.times[i]) * _sinc(half)
        direction = self.headings[i] + half
        x, y = self.points[i]
        return (x + length * math.cos(direction), y + length * math.sin(direction))

    def velocity_at(self, t: float) -> tuple[float, float]:
        if len(self.times) < 2:
            return (0.0, 0.0)
        i, f = self._arc(t)
        heading = self.headings[i] + self.turns[i] * f
        return (self.speeds[i] * math.cos(heading), self.speeds[i] * math.sin(heading))


Segment = StraightSegment | SpiralSegment


@dataclass(frozen=True)
class PursuitPlan:
    """The dominant pursuer's path from one start, and the value of the game there.

    `tracking_time` is t_f*: the longest time any pursuer can guarantee to keep the evader's whole
    reachable set in view (math.inf when it reaches S*). `segments` cover [0, duration]; after the
    last one the pursuer keeps its final velocity when it lost (nothing it does can help) and stands
    still when it reached S*. `position` and `velocity` raise ValueError for negative t.
    """

    word: str
    segments: tuple[Segment, ...]
    tracking_time: float
    terminal: Terminal
    start: tuple[float, float] = field(default=(0.0, 0.0))

    @property
    def pursuer_wins(self) -> bool:
        return self.terminal == "star"

    @property
    def duration(self) -> float:
        return self.segments[-1].t1 if self.segments else 0.0

    def _segment(self, t: float) -> Segment | None:
        if not math.isfinite(t) or t < 0:
            raise ValueError(f"t must be a finite time >= 0 seconds, got {t}")
        for seg in self.segments:
            if t <= seg.t1:
                return seg
        return None

    def position(self, t: float) -> tuple[float, float]:
        """Pursuer position at time t (seconds since the plan's start)."""
        seg = self._segment(t)
        if seg is not None:
            return seg.position(t)
        if not self.segments:
            return self.start
        last = self.segments[-1]
        end = last.end
        if self.pursuer_wins:
            return end
        vx, vy = last.velocity_at(last.t1)
        s = t - last.t1
        return (end[0] + vx * s, end[1] + vy * s)

    def velocity(self, t: float) -> tuple[float, float]:
        """Pursuer velocity at time t (world units per second)."""
        seg = self._segment(t)
        if seg is not None:
            return seg.velocity_at(t)
        if not self.segments or self.pursuer_wins:
            return (0.0, 0.0)
        last = self.segments[-1]
        return last.velocity_at(last.t1)

    def sample_many(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Times 0, dt, ... up to `duration` and the positions there, as arrays."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
        times = np.arange(0.0, self.duration + 0.5 * dt, dt)
        return times, np.array([self.position(float(t)) for t in times])
