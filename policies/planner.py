"""The dominant pursuer's plan for one game: the path behind the value, in world coordinates.

`policies.solver` reduces the game to the canonical frame and decides it; here the decision is
turned into the word (ST, C-ST, ST-C-ST, ...) and its segments, mapped back to the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from policies.paths import PursuitPlan, Segment, SpiralSegment, StraightSegment, Terminal
from policies.solver import (
    CORNER_TOL,
    Ride,
    check_free,
    check_parameters,
    decide,
    reduce_games,
    star_legs,
)
from policies.spirals import HALF_PI, spiral_heading

# Winning plans end with a step this long (seconds) into S* along its bisector (see `_entry`).
STAR_ENTRY_TIME = 0.1
# Normalised length under which a first leg is dropped: the start is on the bar up to float noise.
MIN_LEG = 1e-6


@dataclass(frozen=True)
class _Frame:
    """Maps the canonical normalised frame (relative to the initial bar) back to the world."""

    bar0: float
    mirrored: bool
    corner_angle: float
    length_unit: float
    time_unit: float
    pursuer_speed: float

    def point(self, x: float, y: float) -> tuple[float, float]:
        r, phi = math.hypot(x, y) * self.length_unit, math.atan2(y, x) + self.bar0
        if self.mirrored:
            phi = self.corner_angle - phi
        return (r * math.cos(phi), r * math.sin(phi))

    def velocity(self, heading: float) -> tuple[float, float]:
        phi = heading + self.bar0
        if self.mirrored:
            phi = self.corner_angle - phi
        return (self.pursuer_speed * math.cos(phi), self.pursuer_speed * math.sin(phi))

    def leg(
        self, x: float, y: float, heading: float, tau0: float, length: float
    ) -> StraightSegment:
        return StraightSegment(
            t0=tau0 * self.time_unit,
            duration=length * self.time_unit,
            start=self.point(x, y),
            velocity=self.velocity(heading),
        )

    def spiral(
        self, theta: np.ndarray, rho: np.ndarray, start: tuple[float, float] | None = None
    ) -> SpiralSegment:
        """The ride through the spiral nodes (theta, rho), in world units (see SpiralSegment).

        With `start` (a world point within reach of the first node, a start on the bar up to
        float noise) the ride begins there at time 0 instead, so that the plan has no gap.
        """
        phi = theta + self.bar0
        heading = spiral_heading(theta, rho) + self.bar0
        if self.mirrored:
            phi, heading = self.corner_angle - phi, self.corner_angle - heading
        r = rho * self.length_unit
        points = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
        times = np.sin(theta) * self.time_unit
        if start is not None:
            points[0], times[0] = start, 0.0
        return SpiralSegment.through(times, points, heading, self.pursuer_speed)


@dataclass(frozen=True)
class _Leg:
    """A straight leg in the canonical normalised frame."""

    x: float
    y: float
    heading: float
    tau0: float
    length: float


def _crossing(leg: _Leg, goal: float) -> float | None:
    """Length along `leg` at which its polar angle reaches `goal`, if it does."""
    ux, uy = math.cos(leg.heading), math.sin(leg.heading)
    gx, gy = math.cos(goal), math.sin(goal)
    # Solve cross((x, y) + s u, g) = 0 for s >= 0 (the leg meets the line of S*'s boundary).
    denom = ux * gy - uy * gx
    if abs(denom) < 1e-15:
        return None
    s = -(leg.x * gy - leg.y * gx) / denom
    px, py = leg.x + s * ux, leg.y + s * uy
    if 0.0 <= s <= leg.length and px * gx + py * gy >= 0.0:
        return s
    return None


def _star_leg(x: float, y: float, angle: float, tau0: float, goal: float) -> _Leg | None:
    """The first feasible straight leg from (x, y) at tau0 onto S*'s boundary, if any."""
    ok, length, ux, uy = star_legs(
        np.array(x), np.array(y), np.array(angle), np.array(tau0), np.array(goal)
    )
    if not ok.any():
        return None
    i = int(np.argmax(ok))
    return _Leg(x, y, math.atan2(float(uy[i]), float(ux[i])), tau0, float(length[i]))


def plan_pursuit(
    pursuer: tuple[float, float],
    evader: tuple[float, float],
    *,
    corner_angle: float = math.pi / 2,
    pursuer_speed: float = 1.0,
    evader_speed: float = 0.6,
) -> PursuitPlan:
    """The dominant pursuer's plan from world positions `pursuer` and `evader` (x, y).

    Returns a `PursuitPlan`: word, segments, tracking_time (t_f*, inf when the pursuer wins),
    terminal ("bar", "corner", "star" or "hidden"). The method: docs/planner.md.
    """
    check_parameters(corner_angle, pursuer_speed, evader_speed)
    p = np.asarray(pursuer, dtype=float)
    e = np.asarray(evader, dtype=float)
    if p.shape != (2,) or e.shape != (2,):
        raise ValueError(f"pursuer and evader must be (x, y) pairs, got {p.shape} and {e.shape}")
    check_free("pursuer", p[0:1], p[1:2], corner_angle)
    check_free("evader", e[0:1], e[1:2], corner_angle)
    start = (float(p[0]), float(p[1]))
    red = reduce_games(p[0:1], p[1:2], e[0:1], e[1:2], corner_angle, pursuer_speed, evader_speed)
    if red.in_star[0]:
        return PursuitPlan("S*", (), math.inf, "star", start)
    if red.length_unit[0] == 0.0:
        return PursuitPlan("", (), 0.0, "bar", start)
    if red.hidden[0]:
        return PursuitPlan("", (), 0.0, "hidden", start)
    rho0, psi0, goal = red.rho0, red.psi0, red.goal
    dec = decide(rho0, psi0, goal, red.edge)
    frame = _Frame(
        bar0=float(red.bar0[0]),
        mirrored=bool(red.mirrored[0]),
        corner_angle=corner_angle,
        length_unit=float(red.length_unit[0]),
        time_unit=float(red.time_unit[0]),
        pursuer_speed=pursuer_speed,
    )
    r0, a0, g = float(rho0[0]), float(psi0[0]), float(goal[0])
    x0, y0 = r0 * math.cos(a0), r0 * math.sin(a0)
    ride = dec.rides[0]
    # A start on the bar up to float noise boards the spiral at once; a straight leg is kept
    # however short (dropping it would leave the pursuer to be caught where it stands).
    first = _first_leg(x0, y0, float(dec.theta[0]), float(dec.rho[0]), MIN_LEG if ride else 0.0)
    if dec.wins[0]:
        return _winning_plan(frame, start, x0, y0, a0, first, ride, g)
    value = float(dec.value[0])
    segments, word = _universal_path(frame, x0, y0, first, ride, value)
    terminal: Terminal = "corner" if value >= 1.0 - CORNER_TOL else "bar"
    return PursuitPlan(word, tuple(segments), value * frame.time_unit, terminal, start)


def _first_leg(x0: float, y0: float, theta1: float, rho1: float, min_length: float) -> _Leg | None:
    tx, ty = rho1 * math.cos(theta1), rho1 * math.sin(theta1)
    length = math.hypot(tx - x0, ty - y0)
    if length <= min_length:
        return None
    return _Leg(x0, y0, math.atan2(ty - y0, tx - x0), 0.0, length)


def _universal_path(
    frame: _Frame, x0: float, y0: float, first: _Leg | None, ride: Ride | None, value: float
) -> tuple[list[Segment], str]:
    """Segments of the longest-tracking path (the start is not winning)."""
    if ride is None:
        if first is None:  # out of the bar's reach until the corner escape: hold still
            hold = StraightSegment(0.0, value * frame.time_unit, frame.point(x0, y0), (0.0, 0.0))
            return [hold], "ST"
        length = min(first.length, value - first.tau0)
        return [frame.leg(first.x, first.y, first.heading, 0.0, length)], "ST"
    segments: list[Segment] = []
    if first is not None:
        segments.append(frame.leg(first.x, first.y, first.heading, 0.0, first.length))
    word = "ST-C" if first is not None else "C"
    start = None if first is not None else frame.point(x0, y0)
    i = ride.leave
    if i is None:  # no terminal leg is feasible: ride to the BUP, where the bar catches up
        segments.append(frame.spiral(ride.theta, ride.rho, start))
        return segments, word
    if first is None and i == 0:  # on the bar, leaving at once: a direct ST from the bar
        word = "ST"
    else:  # (a C of zero length when the junction is already the best leave point)
        segments.append(frame.spiral(ride.theta[: i + 1], ride.rho[: i + 1], start))
        word += "-ST"
    th, r = float(ride.theta[i]), float(ride.rho[i])
    ts = math.sin(th)
    leg = frame.leg(r * math.cos(th), r * math.sin(th), float(ride.heading[i]), ts, value - ts)
    segments.append(leg)
    return segments, word


def _winning_plan(
    frame: _Frame,
    start: tuple[float, float],
    x0: float,
    y0: float,
    a0: float,
    first: _Leg | None,
    ride: Ride | None,
    goal: float,
) -> PursuitPlan:
    """A path into S* (any feasible one: in the pursuer's winning region there is no optimum).

    The path runs to S*'s boundary, then takes a short step into S* along its bisector (see
    `_entry`), which is not part of the word: the game is won on the boundary.
    """
    direct = _star_leg(x0, y0, a0, 0.0, goal)
    if direct is None and first is not None and (ride is None or ride.win is None):
        s = _crossing(first, goal)  # the first leg itself crosses into S* (or ends at the corner)
        direct = _Leg(first.x, first.y, first.heading, 0.0, s if s is not None else first.length)
    if direct is not None:
        return _won(frame, start, "ST", [direct], goal)
    if ride is None or ride.win is None:
        raise AssertionError("a won start without a winning path")  # decide's invariant
    segments: list[Segment | _Leg] = []
    word = "C"
    if first is not None:
        segments.append(first)
        word = "ST-C"
    i = ride.win
    th, r = float(ride.theta[i]), float(ride.rho[i])
    x, y, ts = r * math.cos(th), r * math.sin(th), math.sin(th)
    leg = _star_leg(x, y, th, ts, goal) if r > 0 else None
    if leg is None and i == ride.leave and not (goal <= HALF_PI and th >= goal):
        out = _Leg(x, y, float(ride.heading[i]), ts, float(ride.tau_end[i]) - ts)
        s = _crossing(out, goal)  # the terminal leg crosses into S*
        leg = _Leg(x, y, out.heading, ts, s) if s is not None else None
    board = None if first is not None else start  # a start on the bar boards at once
    if leg is None:  # riding on: the bar and the pursuer on it reach S*, or the corner
        segments.append(frame.spiral(ride.theta[: i + 1], ride.rho[: i + 1], board))
        return _won(frame, start, word, segments, goal)
    if first is None and i == 0:
        return _won(frame, start, "ST", [leg], goal)
    segments.append(frame.spiral(ride.theta[: i + 1], ride.rho[: i + 1], board))
    segments.append(leg)
    return _won(frame, start, word + "-ST", segments, goal)


def _won(
    frame: _Frame, start: tuple[float, float], word: str, pieces: list, goal: float
) -> PursuitPlan:
    """A winning plan from its pieces (canonical legs or world segments) and the step into S*."""
    segments = [frame.leg(*_fields(p)) if isinstance(p, _Leg) else p for p in pieces]
    last = segments[-1]
    segments.append(_entry(frame, last.end, last.t1, goal))
    return PursuitPlan(word, tuple(segments), math.inf, "star", start)


def _entry(frame: _Frame, point: tuple[float, float], t0: float, goal: float) -> StraightSegment:
    """STAR_ENTRY_TIME seconds along the bisector of S* from a point of its boundary.

    Continuing the last leg instead could leave a narrow S* again at once (or graze the corner),
    and the environment's agent could then skip S* between two of its steps.
    """
    heading = goal + 0.5 * frame.corner_angle  # S* spans [goal, goal + corner_angle] here
    return StraightSegment(t0, STAR_ENTRY_TIME, point, frame.velocity(heading))


def _fields(leg: _Leg) -> tuple[float, float, float, float, float]:
    return (leg.x, leg.y, leg.heading, leg.tau0, leg.length)
