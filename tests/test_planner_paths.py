"""Plans as paths: drivable on every word, out of the obstacle, and worth what they claim.

`plan.position(t)` is never faster than the pursuer, is the integral of `plan.velocity(t)`, stays
out of the obstacle, and along it the evader's reachable set stays in view until `tracking_time`
(judged by the grid oracle's exact deadline, `grid_value.exact_deadline`, which shares nothing with
the planner).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import Counter

import numpy as np
import pytest
from grid_value import exact_deadline

from corner_env.geometry import in_obstacle
from policies import PursuitPlan, plan_pursuit
from policies.paths import SpiralSegment

ANGLES = (0.4, 0.7, math.pi / 2, 2 * math.pi / 3, 2.6)
# Along a plan, S(p(t)) >= t - VALUE_TOL * tracking_time (1e-7 relative).
VALUE_TOL = 1e-7


def reflect(q: tuple[float, float], alpha: float) -> tuple[float, float]:
    """Reflection across the bisector of S* (maps the obstacle and S* onto themselves)."""
    c, s = math.cos(alpha), math.sin(alpha)
    return (c * q[0] + s * q[1], s * q[0] - c * q[1])


def near_bar_start(rng: np.random.Generator, alpha: float):
    """A start with the pursuer just ahead of the evader's initial bar (or on it), where every
    word occurs; mirrored half of the time, so that pursuers above the corner are covered."""
    while True:
        ve = rng.uniform(0.2, 1.6)
        fe, re = rng.uniform(alpha - math.pi, math.pi), rng.uniform(0.5, 4.0)
        bar = fe - math.pi
        if bar <= alpha - math.pi:
            continue
        ahead = 1e-9 if rng.random() < 0.3 else rng.uniform(0.0, 0.3)
        fp, rp = bar + ahead, re / ve * rng.uniform(0.3, 1.1)
        p = (rp * math.cos(fp), rp * math.sin(fp))
        e = (re * math.cos(fe), re * math.sin(fe))
        if rng.random() < 0.5:
            p, e = reflect(p, alpha), reflect(e, alpha)
        return p, e, ve


def plans_of_every_word(per_kind: int = 2, tries: int = 120) -> list[tuple]:
    """Up to `per_kind` plans of each (word, terminal) at each angle of ANGLES, seeded."""
    rng = np.random.default_rng(80)
    out = []
    for alpha in ANGLES:
        seen: Counter = Counter()
        for _ in range(tries):
            p, e, ve = near_bar_start(rng, alpha)
            plan = plan_pursuit(p, e, corner_angle=alpha, evader_speed=ve)
            key = (plan.word, plan.terminal)
            if plan.segments and seen[key] < per_kind:
                seen[key] += 1
                out.append((alpha, p, e, ve, plan))
    return out


PLANS = plans_of_every_word()


def test_the_plans_cover_every_word_at_every_angle():
    words = Counter(plan.word for *_, plan in PLANS)
    assert {"ST", "C-ST", "ST-C-ST"} <= set(words), words
    for alpha in ANGLES:
        here = {plan.word for a, *_, plan in PLANS if a == alpha}
        assert "ST-C-ST" in here or "C-ST" in here, (alpha, here)
    assert {plan.terminal for *_, plan in PLANS} == {"bar", "corner", "star"}


def _times(plan: PursuitPlan, step: float, rng: np.random.Generator) -> np.ndarray:
    """Random times over the plan and a little past its end (where it keeps going), with the
    segments' ends, where a finite difference straddles two segments."""
    ends = [seg.t1 for seg in plan.segments]
    return np.concatenate(
        [rng.uniform(0.0, plan.duration + 0.05, 200), ends, np.subtract(ends, step / 2)]
    ).clip(0.0)


def test_position_is_never_faster_than_the_pursuer():
    """A chord is never longer than its arc, so an exact path passes at any step; rounding of
    the positions is allowed (a few ulps), nothing else."""
    rng = np.random.default_rng(1)
    for alpha, p, e, ve, plan in PLANS:
        for step in (1e-2, 1e-4, 1e-6):
            t = _times(plan, step, rng)
            a = np.array([plan.position(float(s)) for s in t])
            b = np.array([plan.position(float(s + step)) for s in t])
            travel = np.hypot(*(b - a).T)
            rounding = 8 * np.finfo(float).eps * np.abs(a).max()
            assert np.all(travel <= 1.0 * step + rounding), (
                alpha,
                p,
                e,
                ve,
                plan.word,
                step,
                (travel / step).max(),
            )


def test_position_is_the_integral_of_velocity():
    """Over every segment, position moves by the integral of velocity (Gauss-Legendre on each
    piece where velocity is smooth: a straight leg, or one arc between two spiral nodes)."""
    nodes, weights = np.polynomial.legendre.leggauss(8)
    for alpha, _p, _e, _ve, plan in PLANS:
        for seg in plan.segments:
            if seg.duration <= 0:
                continue
            breaks = getattr(seg, "times", (seg.t0, seg.t1))
            moved = np.zeros(2)
            for a, b in itertools.pairwise(breaks):
                t = 0.5 * (a + b) + 0.5 * (b - a) * nodes
                v = np.array([seg.velocity_at(float(s)) for s in t])
                moved += 0.5 * (b - a) * (weights[:, None] * v).sum(0)
                assert np.all(np.hypot(*v.T) <= 1.0 * (1 + 1e-12))
            expected = np.subtract(seg.position(seg.t1), seg.position(seg.t0))
            assert moved == pytest.approx(expected, abs=1e-12), (alpha, plan.word, seg.kind)
            # and plan.velocity is the segment's inside it
            mid = 0.5 * (seg.t0 + seg.t1)
            assert plan.velocity(mid) == seg.velocity_at(mid)


def test_paths_stay_out_of_the_obstacle():
    for alpha, p, e, _ve, plan in PLANS:
        t = np.linspace(0.0, plan.duration, 3001)
        pos = np.array([plan.position(float(s)) for s in t])
        r = np.hypot(*pos.T)
        # Points of the obstacle's closure count only where they are off its boundary.
        inside = in_obstacle(pos[:, 0], pos[:, 1], alpha)
        depth = np.minimum(-pos[:, 1], pos[:, 0] * math.sin(alpha) - pos[:, 1] * math.cos(alpha))
        assert not np.any(inside & (r > 1e-9) & (np.abs(depth) > 1e-9)), (alpha, p, e, plan.word)


def _deadline_along(plan: PursuitPlan, e, alpha, ve, until: float, n: int = 600):
    t = np.concatenate([np.linspace(0.0, until, n), until * (1 - np.logspace(-9, -2, 40))])
    pos = np.array([plan.position(float(s)) for s in t])
    return t, exact_deadline(pos, e, corner_angle=alpha, evader_speed=ve)


def test_the_claimed_value_is_achieved_along_the_plan():
    """Along its own path every plan keeps the reachable set in view until tracking_time (to
    VALUE_TOL relative), and a winning plan until it is in S*."""
    checked = Counter()
    for alpha, p, e, ve, plan in PLANS:
        until = plan.tracking_time if math.isfinite(plan.tracking_time) else plan.duration
        t, deadline = _deadline_along(plan, e, alpha, ve, until)
        late = t - deadline
        assert late.max() <= VALUE_TOL * until, (alpha, p, e, ve, plan.word, late.max() / until)
        checked[plan.word] += 1
    assert checked["ST-C-ST"] >= 5 and checked["C-ST"] >= 5


def test_regression_st_c_st_claimed_more_than_its_path():
    """The planner once claimed 2.6428502 s from its spiral table while its own path
    let the reachable set out of view at 2.6427290 s (the paper's semi-analytic value 2.6427292).
    """
    alpha = 2 * math.pi / 3
    e = (0.717424, -0.152093)
    plan = plan_pursuit((-3.667396, 0.902057), e, corner_angle=alpha, evader_speed=0.2)
    assert plan.word == "ST-C-ST"
    assert plan.tracking_time == pytest.approx(2.6427292, abs=1e-6)
    t, deadline = _deadline_along(plan, e, alpha, 0.2, plan.tracking_time)
    assert np.all(t - deadline <= VALUE_TOL * plan.tracking_time)


def test_regression_spiral_faster_than_the_pursuer():
    """Finite differences of position at 1e-4 s were once 0.5 % over the speed."""
    plan = plan_pursuit(
        (-5.299452, 1.629361), (2.806016, -0.834492), corner_angle=0.7, evader_speed=0.45
    )
    assert "C" in plan.word
    t = np.arange(0.0, plan.duration - 1e-4, 1e-4)
    pos = np.array([plan.position(float(s)) for s in np.append(t, t[-1] + 1e-4)])
    assert np.hypot(*np.diff(pos, axis=0).T).max() <= 1e-4 + 1e-14


@pytest.mark.parametrize("corner_angle", [0.5, 1.2, math.pi / 2, 2.4])
def test_a_won_plan_enters_s_star_on_its_boundary(corner_angle):
    """A winning path runs to S*'s boundary (where the game is won), then steps inside: the
    point where its last word segment ends lies on one of S*'s two boundary rays."""
    rng = np.random.default_rng(5)
    checked = 0
    while checked < 40:
        fe, fp = rng.uniform(corner_angle - math.pi, math.pi, 2)
        re, rp = rng.uniform(0.5, 5.0), rng.uniform(0.5, 6.0)
        p = (rp * math.cos(fp), rp * math.sin(fp))
        e = (re * math.cos(fe), re * math.sin(fe))
        try:
            plan = plan_pursuit(p, e, corner_angle=corner_angle, evader_speed=0.8)
        except ValueError:  # a start in the obstacle
            continue
        if plan.terminal != "star" or plan.word == "S*":
            continue
        x, y = plan.segments[-1].start  # the step into S* starts where the word ends
        to_ray = min(abs(y), abs(x * math.sin(corner_angle) - y * math.cos(corner_angle)))
        assert to_ray < 1e-9 * max(1.0, math.hypot(x, y)), (p, e, plan.word, (x, y))
        # On the rays, not on their extensions behind the corner (which is S*'s apex).
        assert x * math.cos(corner_angle / 2) + y * math.sin(corner_angle / 2) >= -1e-12
        checked += 1


def test_a_spiral_node_at_full_reach_is_ridden_straight():
    """Regression (a value-shaping step of the demo's training): a node at the pursuer's full
    reach whose chord the world frame rounded 3e-13 too long made `plan_pursuit` raise."""
    plan = plan_pursuit(
        (-3.6450588175146446, 0.25499401654640963), (0.9472222866465241, 1.9451181224585008)
    )
    assert "C" in plan.word
    times = np.linspace(0.0, plan.duration, 4001)
    points = np.array([plan.position(float(t)) for t in times])
    speeds = np.hypot(*np.diff(points, axis=0).T) / np.diff(times)
    assert speeds.max() <= 1.0 + 1e-9  # the default pursuer speed, up to rounding


# --- after the plan's end, rides through given nodes, plans as values -------------------------

WON = ((2.0, -3.0), (1.0, 2.0))  # the pursuer reaches S*
CORNER = ((2.03, -5.26), (1.04, 2.25))  # the evader escapes round the corner at t_f* ~ 4.1 s
BAR = ((-4.69, 3.39), (2.63, -1.07))  # the evader escapes across the bar at t_f* ~ 4.0 s
RIDE = ((-1.59, -0.93), (0.91, -0.63))  # at corner angle 0.4 the pursuer rides the bar (ST-C-ST)


@pytest.mark.parametrize(("start", "terminal"), [(WON, "star"), (CORNER, "corner"), (BAR, "bar")])
def test_velocity_is_the_derivative_of_position_past_the_plans_end(start, terminal) -> None:
    """After the plan's last segment the velocity is still the derivative of the position:
    standing still once in S*, coasting on where the evader is lost."""
    plan = plan_pursuit(*start)
    assert plan.terminal == terminal and plan.segments
    h = 1e-6
    for t in (0.5 * plan.duration, plan.duration + 0.5, plan.duration + 3.0):
        slope = (np.subtract(plan.position(t + h), plan.position(t - h))) / (2 * h)
        np.testing.assert_allclose(plan.velocity(t), slope, atol=1e-6)
    if terminal == "star":
        assert plan.velocity(plan.duration + 1.0) == (0.0, 0.0)


def _circle(nodes: int, radius: float, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes (times, points, headings) of a counter-clockwise circle about the origin at angular
    rate `rate` (radians per second), headings tangent to it."""
    times = np.linspace(0.0, 1.5, nodes)
    angle = 0.3 + rate * times
    points = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    return times, points, angle + 0.5 * math.pi


@pytest.mark.parametrize("nodes", [2, 3, 9])
def test_arcs_through_nodes_on_a_circle_are_that_circle(nodes) -> None:
    """Between two nodes the ride is the circular arc that starts along the first node's heading
    and turns by the change of heading: for nodes on a circle, with their tangent headings and
    room to spare in speed, that is the circle itself, run at its own speed (closed form)."""
    radius, rate = 2.0, 0.8
    times, points, headings = _circle(nodes, radius, rate)
    ride = SpiralSegment.through(times, points, headings, pursuer_speed=2.0 * radius * rate)
    for t in np.linspace(0.0, 1.5, 31):
        angle = 0.3 + rate * t
        expected = (radius * math.cos(angle), radius * math.sin(angle))
        assert ride.position(float(t)) == pytest.approx(expected, abs=1e-12)
        speed = radius * rate
        tangent = (-speed * math.sin(angle), speed * math.cos(angle))
        assert ride.velocity_at(float(t)) == pytest.approx(tangent, abs=1e-12)


def test_a_ride_of_two_nodes_runs_between_them() -> None:
    """A ride left at its second node has one arc: it runs it (a straight chord here, at the
    constant speed chord / duration), it does not stand on its first node."""
    heading = math.atan2(0.8, 0.6)
    ride = SpiralSegment.through(
        np.array([1.0, 2.0]), np.array([[0.0, 1.0], [0.6, 1.8]]), np.array([heading] * 2), 1.0
    )
    assert ride.position(1.25) == pytest.approx((0.15, 1.2), abs=1e-12)
    assert ride.velocity_at(1.25) == pytest.approx((0.6, 0.8), abs=1e-12)
    assert ride.end == pytest.approx((0.6, 1.8), abs=1e-12)


def test_paths_are_immutable_values() -> None:
    """A plan and its segments are small immutable values: fields cannot be reassigned, and
    equal plans hash alike (a cache or a set of plans relies on it)."""
    plan = plan_pursuit(*RIDE, corner_angle=0.4)
    assert plan.word == "ST-C-ST"
    for value in (plan, *plan.segments):
        field = dataclasses.fields(value)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(value, field, getattr(value, field))
    again = plan_pursuit(*RIDE, corner_angle=0.4)
    assert again is not plan and again == plan and hash(again) == hash(plan)


@pytest.mark.parametrize("dt", [0.25, 0.1, 0.07])
def test_sample_many_samples_the_whole_plan_at_even_times(dt) -> None:
    """Times 0, dt, 2 dt, ... to the plan's end (the last within half a step of it, not past),
    and the plan's position at each."""
    plan = plan_pursuit(*RIDE, corner_angle=0.4)
    times, positions = plan.sample_many(dt)
    count = math.floor(plan.duration / dt + 0.5) + 1  # k dt for k dt < duration + dt / 2
    np.testing.assert_allclose(times, dt * np.arange(count), rtol=0, atol=1e-12)
    assert abs(times[-1] - plan.duration) <= 0.5 * dt
    np.testing.assert_array_equal(positions, [plan.position(float(t)) for t in times])


@pytest.mark.parametrize("dt", [0.0, -0.1, math.inf, -math.inf, math.nan])
def test_sample_many_refuses_a_step_that_is_not_positive_and_finite(dt) -> None:
    plan = plan_pursuit(*RIDE, corner_angle=0.4)
    with pytest.raises(ValueError, match="dt must be a positive finite number"):
        plan.sample_many(dt)
