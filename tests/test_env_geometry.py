"""corner_env.geometry: closed-form cases, array behaviour, and the reflection's symmetries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corner_env.geometry import (
    bar_angle,
    distance_to_obstacle,
    in_obstacle,
    in_star_region,
    polar_angle,
    reflect_across_bisector,
    unit_vector,
    velocity_toward,
    wrap_angle,
)

ANGLES = [0.2, 1.0, math.pi / 2, 2.5, 3.1]


def _points(seed, count=4000, reach=5.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-reach, reach, (count, 2))


@pytest.mark.parametrize("alpha", ANGLES)
def test_polar_angle_range_and_regions(alpha):
    points = _points(1)
    angle = polar_angle(points[:, 0], points[:, 1], alpha)
    assert np.all((alpha - math.pi < angle) & (angle <= alpha + math.pi))
    np.testing.assert_allclose(np.cos(angle), points[:, 0] / np.hypot(*points.T))
    np.testing.assert_allclose(np.sin(angle), points[:, 1] / np.hypot(*points.T))
    # The regions by angle agree with the cross-product tests.
    np.testing.assert_array_equal(angle >= math.pi, in_obstacle(points[:, 0], points[:, 1], alpha))
    np.testing.assert_array_equal(
        (angle >= 0.0) & (angle <= alpha), in_star_region(points[:, 0], points[:, 1], alpha)
    )


def test_polar_angle_closed_form_cases():
    alpha = math.pi / 2
    assert polar_angle(1.0, 0.0, alpha) == 0.0
    assert polar_angle(-1.0, 0.0, alpha) == pytest.approx(math.pi)  # on E1: obstacle
    assert polar_angle(0.0, -1.0, alpha) == pytest.approx(1.5 * math.pi)  # on E2: obstacle
    assert polar_angle(1.0, -1.0, alpha) == pytest.approx(-math.pi / 4)  # free, below S*
    assert polar_angle(-1.0, 1e-12, alpha) < math.pi  # just above E1: free
    assert polar_angle(0.0, 0.0, alpha) == 0.0


def test_wrap_angle_is_exact_inside_the_turn_and_periodic():
    alpha = 1.3
    angles = np.linspace(alpha - math.pi + 1e-9, alpha + math.pi, 101)
    np.testing.assert_array_equal(wrap_angle(angles, alpha), angles)
    for turns in (-3, -1, 1, 4):
        np.testing.assert_allclose(wrap_angle(angles + 2 * math.pi * turns, alpha), angles)
    assert wrap_angle(alpha - math.pi, alpha) == pytest.approx(alpha + math.pi)


def test_region_tests_on_plain_floats():
    alpha = math.pi / 2
    assert in_star_region(1.0, 2.0, alpha)
    assert not in_star_region(-1.0, 2.0, alpha)
    assert in_obstacle(-1.0, -2.0, alpha)
    assert not in_obstacle(1.0, -2.0, alpha)
    assert in_star_region(0.0, 0.0, alpha) and in_obstacle(0.0, 0.0, alpha)  # the vertex: both


@pytest.mark.parametrize("alpha", ANGLES)
def test_reflection_maps_obstacle_and_star_to_themselves(alpha):
    points = _points(2)
    mirrored = reflect_across_bisector(points, alpha)
    for region in (in_obstacle, in_star_region):
        np.testing.assert_array_equal(
            region(points[:, 0], points[:, 1], alpha), region(mirrored[:, 0], mirrored[:, 1], alpha)
        )
    np.testing.assert_allclose(reflect_across_bisector(mirrored, alpha), points, atol=1e-12)
    np.testing.assert_allclose(np.hypot(*mirrored.T), np.hypot(*points.T))
    # It swaps the lower component of free space (alpha - pi, 0) with the upper (alpha, pi).
    angle = polar_angle(points[:, 0], points[:, 1], alpha)
    lower = (angle > alpha - math.pi) & (angle < 0.0)
    upper_after = polar_angle(mirrored[:, 0], mirrored[:, 1], alpha)
    assert np.all((upper_after[lower] > alpha) & (upper_after[lower] < math.pi))


def test_reflection_rejects_wrong_shape():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 2\)"):
        reflect_across_bisector(np.zeros(3), 1.0)


@pytest.mark.parametrize("alpha", ANGLES)
def test_distance_to_obstacle(alpha):
    points = _points(3)
    distance = distance_to_obstacle(points[:, 0], points[:, 1], alpha)
    inside = in_obstacle(points[:, 0], points[:, 1], alpha)
    assert np.all(distance[inside] == 0.0)
    assert np.all(distance[~inside] > 0.0)
    # Brute force: the nearest of many points sampled along the two edges.
    along = np.linspace(0.0, 20.0, 20001)
    edges = np.concatenate(
        [np.outer(along, (math.cos(a), math.sin(a))) for a in (math.pi, math.pi + alpha)]
    )
    sample = points[~inside][:200]
    brute = np.min(np.hypot(*(sample[:, None, :] - edges[None]).transpose(2, 0, 1)), axis=1)
    np.testing.assert_allclose(distance[~inside][:200], brute, atol=1e-3)


def test_bar_angle_closed_form():
    e0 = np.array([-2.0, 1.0])
    phi = math.atan2(1.0, -2.0)
    radius = math.hypot(-2.0, 1.0)
    assert bar_angle(e0, 0.0, 0.6, math.pi / 2) == pytest.approx(phi)
    assert bar_angle(e0, 1.0, 0.6, math.pi / 2) == pytest.approx(phi + math.asin(0.6 / radius))
    deadline = radius / 0.6
    assert bar_angle(e0, deadline, 0.6, math.pi / 2) == pytest.approx(phi + math.pi / 2)
    assert bar_angle(e0, 10 * deadline, 0.6, math.pi / 2) == pytest.approx(phi + math.pi / 2)
    assert bar_angle((0.0, 0.0), 0.0, 0.6, math.pi / 2) == pytest.approx(math.pi / 2)


def test_bar_is_tangent_to_the_reachable_disc_and_monotone():
    e0 = np.array([-1.5, 2.0])
    times = np.linspace(0.0, 4.0, 50)
    angles = bar_angle(np.broadcast_to(e0, (50, 2)), times, 0.6, math.pi / 2)
    assert np.all(np.diff(angles) >= 0.0)  # the bar turns counterclockwise as the disc grows
    before = times < np.hypot(*e0) / 0.6
    direction = np.stack((np.cos(angles), np.sin(angles)), axis=-1)[before]
    # Distance from e0 to the line through the corner equals the disc's radius.
    gap = np.abs(direction[:, 0] * e0[1] - direction[:, 1] * e0[0])
    np.testing.assert_allclose(gap, 0.6 * times[before], atol=1e-12)


def test_heading_helpers_act_the_same_on_one_game_and_on_many():
    """velocity_toward and unit_vector of an (N, 2) stack are those of each row alone, bit for
    bit: a target within reach is landed on, a farther one gets a unit command, zero stays zero."""
    rng = np.random.default_rng(5)
    position = rng.uniform(-3.0, 3.0, (64, 2))
    target = rng.uniform(-3.0, 3.0, (64, 2))
    target[:3] = position[:3]  # no move at all
    many = velocity_toward(position, target, 0.5)
    assert many.dtype == np.float32
    for k in range(64):
        assert many[k].tolist() == velocity_toward(position[k], target[k], 0.5).tolist()
    lengths = np.hypot(*((target - position) / 0.5).T)
    far = lengths > 1.0
    np.testing.assert_allclose(np.hypot(*many[far].T), 1.0, rtol=1e-6)
    np.testing.assert_allclose(many[~far], ((target - position) / 0.5)[~far], rtol=1e-6)
    directions = unit_vector(target - position)
    for k in range(64):
        assert directions[k].tolist() == unit_vector(target[k] - position[k]).tolist()
    assert directions[:3].tolist() == [[0.0, 0.0]] * 3
    np.testing.assert_allclose(np.hypot(*directions[3:].T), 1.0, rtol=1e-6)
