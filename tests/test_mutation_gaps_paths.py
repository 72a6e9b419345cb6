"""Plans where mutation testing (tools/mutation.py) found no test: after the plan's last segment
the velocity is still the derivative of the position (standing still in S*, coasting when lost);
a ride's arcs against a circle they must reproduce exactly; a ride of a single arc; paths are
immutable values."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from policies import plan_pursuit
from policies.paths import SpiralSegment

WON = ((2.0, -3.0), (1.0, 2.0))  # the pursuer reaches S*
CORNER = ((2.03, -5.26), (1.04, 2.25))  # the evader escapes round the corner at t_f* ~ 4.1 s
BAR = ((-4.69, 3.39), (2.63, -1.07))  # the evader escapes across the bar at t_f* ~ 4.0 s
RIDE = ((-1.59, -0.93), (0.91, -0.63))  # at corner angle 0.4 the pursuer rides the bar (ST-C-ST)


@pytest.mark.parametrize(("start", "terminal"), [(WON, "star"), (CORNER, "corner"), (BAR, "bar")])
def test_velocity_is_the_derivative_of_position_past_the_plan(start, terminal) -> None:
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
    """A plan and its segments are values (STYLE: a path is a small immutable value): fields
    cannot be reassigned, and equal plans hash alike (a cache or a set of plans relies on it)."""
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
