"""Pursuer paths as small immutable values: straight legs (ST), bar-riding spirals (C), plans.

A `PursuitPlan` is what `policies.plan_pursuit` returns: its word ("ST", "C-ST", "ST-C-ST", ...),
its segments in world coordinates and seconds, the value of the game from the start it was planned
for (`tracking_time`, math.inf when the pursuer wins) and how the game ends (`terminal`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Terminal = Literal["bar", "corner", "star", "hidden"]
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


@dataclass(frozen=True)
class SpiralSegment(_Timed):
    """C: the pursuer rides the bar at full speed (eq. (14), corrected).

    The polar angle follows the bar exactly, phi(t) = bar0 + asin(v_e t / R_e) (mirrored when the
    game was solved in the reflected frame); the radius is tabulated at `times` from an RK4
    integration of the spiral and interpolated linearly (the radius is smooth and the samples
    dense, so the interpolation error is far below a simulation step's travel).
    """

    t0: float
    duration: float
    times: tuple[float, ...]
    radii: tuple[float, ...]
    bar0: float  # canonical polar angle of the bar at t = 0
    turn_rate: float  # v_e / R_e: the bar is at bar0 + asin(turn_rate * t)
    mirrored: bool  # the world frame is the canonical one reflected across the bisector of S*
    corner_angle: float
    pursuer_speed: float
    kind: Literal["C"] = "C"

    def _polar(self, t: float) -> tuple[float, float]:
        r = float(np.interp(t, self.times, self.radii))
        phi = self.bar0 + math.asin(min(1.0, self.turn_rate * t))
        if self.mirrored:
            phi = self.corner_angle - phi
        return r, phi

    def position(self, t: float) -> tuple[float, float]:
        r, phi = self._polar(t)
        return (r * math.cos(phi), r * math.sin(phi))

    def velocity_at(self, t: float) -> tuple[float, float]:
        r, phi = self._polar(t)
        omega = self.turn_rate / math.sqrt(max(1e-300, 1.0 - (self.turn_rate * t) ** 2))
        tangential = omega * r  # eq. (14): v_t = omega r, v_r = -sqrt(v_p^2 - v_t^2)
        radial = -math.sqrt(max(0.0, self.pursuer_speed**2 - tangential**2))
        if self.mirrored:
            tangential = -tangential
        c, s = math.cos(phi), math.sin(phi)
        return (radial * c - tangential * s, radial * s + tangential * c)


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
