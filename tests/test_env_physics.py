"""The env's physics and sight line against closed forms written here, not taken from corner_env."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corner_env import LOS_TOLERANCE, parallel_env
from corner_env.corner_tracking import CONTACT_GAP

ANGLES = [0.3, math.pi / 2, 2.2, 3.0]


def _edges(alpha):
    """Unit vectors along E1 and E2, the obstacle's edges from the corner."""
    return np.array([-1.0, 0.0]), np.array([math.cos(math.pi + alpha), math.sin(math.pi + alpha)])


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _depth(p, e, alpha):
    """How far the segment p-e reaches past both edge lines into the obstacle wedge.

    cross(u1, x) and cross(x, u2) are the distances of x past the lines of E1 and E2 (positive on
    the obstacle's side), and for a wedge narrower than pi the obstacle is where both are positive.
    Along the segment both are linear, so the largest of their minimum is at an end or where the
    two are equal. Positive: the segment cuts the obstacle that deep; zero: it touches it.
    """
    u1, u2 = _edges(alpha)
    f0, f1, g0, g1 = _cross(u1, p), _cross(u1, e), _cross(p, u2), _cross(e, u2)
    best = np.maximum(np.minimum(f0, g0), np.minimum(f1, g1))
    slope = (f1 - f0) - (g1 - g0)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.clip((g0 - f0) / slope, 0.0, 1.0)
    s = np.where(np.isfinite(s), s, 0.0)
    return np.maximum(best, np.minimum(f0 + s * (f1 - f0), g0 + s * (g1 - g0)))


def _clearance(point, alpha):
    """Distance from the point to the obstacle; negative inside it (minus the depth)."""
    u1, u2 = _edges(alpha)
    inside_by = np.minimum(_cross(u1, point), _cross(point, u2))
    to_rays = []
    for u in (u1, u2):
        along = np.maximum(0.0, point @ u)
        to_rays.append(np.hypot(*(point - along[..., None] * u).T))
    return np.where(inside_by >= 0.0, -inside_by, np.minimum(*to_rays))


def _sample_free(rng, alpha, count, low, high):
    """Points of free space at distance [low, high] from the corner.

    Three in four lie outside S*, where the shadows are: for a wide corner that is two thin
    wedges, which uniform draws over free space would hardly ever hit.
    """
    radius = rng.uniform(low, high, count)
    width = math.pi - alpha  # of each of the two wedges of free space outside S*
    offset = rng.uniform(0.0, 2 * width, count)
    outside = np.where(offset < width, alpha - math.pi + offset, alpha + offset - width)
    anywhere = rng.uniform(alpha - math.pi, math.pi, count)
    angle = np.where(rng.random(count) < 0.75, outside, anywhere)
    points = np.stack((radius * np.cos(angle), radius * np.sin(angle)), axis=-1)
    return points[_clearance(points, alpha) > 0.0]


def _env_sees(game, p, e):
    """The env's verdict on a pair: reset refuses a start where the two do not see each other."""
    try:
        _, infos = game.reset(options={"pursuer": tuple(p), "evader": tuple(e)})
    except ValueError as error:
        assert "do not see each other" in str(error)
        return False
    assert infos["pursuer"]["los"]
    return True


@pytest.mark.parametrize("alpha", ANGLES)
def test_line_of_sight_matches_closed_form(alpha):
    rng = np.random.default_rng(int(alpha * 1000))
    game = parallel_env(corner_angle=alpha)
    far = _sample_free(rng, alpha, 1600, 1e-3, 9.0)
    near = _sample_free(rng, alpha, 1600, 1e-6, 0.4)  # around the corner itself
    points = np.concatenate((far, near))
    rng.shuffle(points)
    pairs = points[: len(points) // 2 * 2].reshape(-1, 2, 2)
    depths = _depth(pairs[:, 0], pairs[:, 1], alpha)
    decided = np.abs(depths - LOS_TOLERANCE) > 1e-9  # leave out rounding-level ties
    verdicts = [_env_sees(game, p, e) for (p, e), keep in zip(pairs, decided, strict=True) if keep]
    expected = list(depths[decided] < LOS_TOLERANCE)
    assert verdicts == expected
    assert min(sum(expected), len(expected) - sum(expected)) > 40  # both verdicts are tested


@pytest.mark.parametrize("alpha", ANGLES)
def test_sight_lines_through_or_beside_the_vertex(alpha):
    """Pairs on a line through the corner see each other; tilt the line into the obstacle by more
    than the tolerance and they do not."""
    rng = np.random.default_rng(7)
    game = parallel_env(corner_angle=alpha)
    checked = 0
    width = math.pi - alpha  # of each of the two wedges of free space outside S*
    for _ in range(300):
        # p outside S*, so that the opposite direction is in free space too.
        offset = rng.uniform(0.0, 2 * width)
        angle = alpha - math.pi + offset if offset < width else alpha + offset - width
        near, far = rng.uniform(0.5, 3.0), rng.uniform(0.5, 3.0)
        p = near * np.array([math.cos(angle), math.sin(angle)])
        e = -far * np.array([math.cos(angle), math.sin(angle)])
        if min(_clearance(p, alpha), _clearance(e, alpha)) <= 0.0:
            continue
        checked += 1
        assert abs(_depth(p, e, alpha)) < 1e-12
        assert _env_sees(game, p, e)
        for tilt in (1e-3, -1e-3):  # turn e about p: one way into the obstacle, one way clear
            turn = np.array([[math.cos(tilt), -math.sin(tilt)], [math.sin(tilt), math.cos(tilt)]])
            tilted = p + turn @ (e - p)
            depth = _depth(p, tilted, alpha)
            if _clearance(tilted, alpha) <= 0.0 or abs(depth) < 10 * LOS_TOLERANCE:
                continue
            assert _env_sees(game, p, tilted) == (depth < 0)
    assert checked > 50


@pytest.mark.parametrize("alpha", ANGLES)
def test_line_of_sight_during_random_play_matches_closed_form(alpha):
    rng = np.random.default_rng(11)
    game = parallel_env(
        corner_angle=alpha,
        arena_half_width=4.0,
        pursuer_distance=(0.3, 3.0),
        evader_distance=(0.3, 3.0),
    )
    steps = 0
    for seed in range(60):
        _, infos = game.reset(seed=seed)
        while game.agents:
            # Drift towards the corner, where sight lines graze the vertex.
            actions = {
                agent: rng.uniform(-1, 1, 2) - 0.3 * np.sign(infos[agent][f"{agent}_position"])
                for agent in game.agents
            }
            _, _, _, _, infos = game.step(actions)
            p = np.array(infos["pursuer"]["pursuer_position"])
            e = np.array(infos["pursuer"]["evader_position"])
            depth = _depth(p, e, alpha)
            if abs(depth - LOS_TOLERANCE) > 1e-9:
                assert infos["pursuer"]["los"] == (depth < LOS_TOLERANCE)
            steps += 1
    assert steps > 1000


def _drive(game, start, heading, steps, agent):
    """Reset with `agent` at `start`, drive it by `heading(position)`; yield its positions.

    The other agent waits in S*, which every point of free space sees (S* is where all of free
    space is visible), so the episode cannot end by a lost sight line.
    """
    other = "evader" if agent == "pursuer" else "pursuer"
    alpha, half = game.config.corner_angle, game.config.arena_half_width
    parked = 0.5 * half * np.array([math.cos(alpha / 2), math.sin(alpha / 2)])
    _, infos = game.reset(options={agent: tuple(start), other: tuple(parked)})
    position = np.array(infos[agent][f"{agent}_position"])
    for _ in range(steps):
        _, _, _, _, infos = game.step({agent: heading(position), other: np.zeros(2)})
        position = np.array(infos[agent][f"{agent}_position"])
        yield position
    assert game.agents, "the drive outlasted the episode"


def _towards(target):
    def heading(position):
        gap = np.asarray(target) - position
        length = np.hypot(*gap)
        return gap / length if length > 1e-12 else np.zeros(2)

    return heading


def _ray(angle, length):
    return length * np.array([math.cos(angle), math.sin(angle)])


@pytest.mark.parametrize("alpha", ANGLES)
@pytest.mark.parametrize("agent", ["pursuer", "evader"])
def test_agents_driven_into_the_obstacle_never_enter(alpha, agent):
    game = parallel_env(
        corner_angle=alpha, terminate_in_star=False, pursuer_speed=1.4, evader_speed=1.4
    )
    # Straight at the vertex; through the obstacle along its bisector; into it just past E1 and
    # just past E2, so that the agent ends up pressed against an edge and sliding along it.
    targets = [
        np.zeros(2),
        _ray(math.pi + alpha / 2, 5.0),
        _ray(math.pi + 0.05 * alpha, 5.0),
        _ray(math.pi + 0.95 * alpha, 5.0),
    ]
    worst = np.inf
    free_half_width = math.pi - alpha / 2 - 0.1  # free space is alpha / 2 +- (pi - alpha / 2)
    for turn in np.linspace(-free_half_width, free_half_width, 24):
        start = _ray(alpha / 2 + turn, 1.5)
        if _clearance(start, alpha) <= 0.0:
            continue
        for target in targets:
            for position in _drive(game, start, _towards(target), 60, agent):
                worst = min(worst, float(_clearance(position, alpha)))
    # Pressed agents sit on the obstacle, CONTACT_GAP off it, never inside.
    assert 0.0 < worst < 2 * CONTACT_GAP


def test_agent_pressed_against_an_edge_slides_without_friction():
    game = parallel_env(max_cycles=100, terminate_in_star=False)
    # The evader presses into E1 (the negative x-axis) at 45 degrees: it should stop on it and
    # slide along it at the tangential part of its speed, to the step.
    press = np.array([-1.0, -1.0]) / math.sqrt(2)
    positions = np.array(list(_drive(game, (-0.5, 0.3), lambda _: press, 60, "evader")))
    settled = positions[15:]  # 0.3 / (0.6 / sqrt 2) = 14.1 steps to reach the edge
    np.testing.assert_allclose(settled[:, 1], CONTACT_GAP, rtol=1e-6)
    np.testing.assert_allclose(np.diff(settled[:, 0]), -0.05 * 0.6 / math.sqrt(2), rtol=1e-9)


@pytest.mark.parametrize("alpha", [0.3, math.pi / 2])
def test_agent_sliding_along_an_edge_rounds_the_corner(alpha):
    """Pressed into E1 while running at the corner, the evader slides along E1, passes the
    vertex exactly (points, no disc to round it) and runs on in the same direction."""
    game = parallel_env(corner_angle=alpha, terminate_in_star=False, max_cycles=100)
    heading = np.array([math.cos(-0.1), math.sin(-0.1)])  # rightwards, pressing down into E1
    positions = np.array(list(_drive(game, (-0.6, 0.01), lambda _: heading, 40, "evader")))
    on_edge = positions[:, 0] < 0.0
    assert on_edge.sum() > 10 and (~on_edge).sum() > 10
    # 0.01 / (0.05 * 0.6 * sin 0.1) = 3.3 steps to reach E1
    np.testing.assert_allclose(positions[on_edge][4:, 1], CONTACT_GAP, rtol=1e-6)
    past = positions[~on_edge][1:]  # free again: it moves as commanded, into S*
    steps = np.diff(past, axis=0)
    np.testing.assert_allclose(steps, np.tile(0.05 * 0.6 * heading, (len(steps), 1)), atol=1e-12)
    assert np.all(_clearance(positions, alpha) > 0.0)


@pytest.mark.parametrize("agent", ["pursuer", "evader"])
@pytest.mark.parametrize(
    ("start", "target"),
    [
        ((1.8, 0.9), (6.0, 6.0)),
        ((1.8, -0.9), (6.0, -6.0)),
        ((-1.0, 1.5), (-6.0, 6.0)),
        ((-1.0, 1.5), (-6.0, 1.5)),
        ((1.0, -1.0), (1.0, -6.0)),
    ],
)
def test_walls_hold_the_agents_in_the_arena(agent, start, target):
    half = 3.0
    game = parallel_env(
        arena_half_width=half,
        pursuer_distance=(0.5, 2.5),
        evader_distance=(0.5, 2.5),
        terminate_in_star=False,
        pursuer_speed=1.4,
        evader_speed=1.4,
    )
    positions = np.array(list(_drive(game, start, _towards(target), 150, agent)))
    extreme = np.max(np.abs(positions))
    assert half - 2 * CONTACT_GAP < extreme < half
    assert np.all(np.abs(game.state()[:4]) <= 1.0)


def test_agents_pass_through_each_other():
    game = parallel_env(terminate_in_star=False)
    game.reset(options={"pursuer": (3.0, 1.0), "evader": (1.0, 1.0)})
    for _ in range(40):
        _, _, _, _, infos = game.step({"pursuer": [-1.0, 0.0], "evader": [1.0, 0.0]})
    # Head-on for 2 s: each went its full way, as if the other were not there.
    np.testing.assert_allclose(infos["pursuer"]["pursuer_position"], (1.0, 1.0), atol=1e-9)
    np.testing.assert_allclose(infos["pursuer"]["evader_position"], (2.2, 1.0), atol=1e-9)
