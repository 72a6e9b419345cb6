"""The env's physics and sight line against closed forms written here, not taken from corner_env."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corner_env import LOS_TOLERANCE, parallel_env
from corner_env.config import CONTACT_GAP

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


# --- long moves, huge commands, starts by the walls ----------------------------------------------


def _pocket(alpha, half):
    """Where edge E2 meets the arena's wall: the pocket of free space between them is acute."""
    c, s = math.cos(math.pi + alpha), math.sin(math.pi + alpha)
    reach = half / max(abs(c), abs(s))
    return np.array([reach * c, reach * s])


@pytest.mark.parametrize("alpha", [0.3, 1.0, 2.0, 2.9])
@pytest.mark.parametrize("move", [0.05, 0.75, 4.0, 60.0])
def test_long_moves_into_the_pockets_stay_in_the_arena_and_out_of_the_obstacle(alpha, move):
    """Regression: with a move of 0.65 or more, an agent pushed into the pocket where E2 meets a
    wall left the arena (the nudge off E2 put it inside the wall, and the next cast started there).
    Here it is driven at the pocket, along the wall into it and into the wall beside it."""
    half = 10.0
    game = parallel_env(
        corner_angle=alpha, terminate_in_star=False, evader_speed=move / 0.5, dt=0.5
    )
    pocket = _pocket(alpha, half)
    inward = -pocket / np.hypot(*pocket)  # from the pocket towards the corner, along E2
    axis = int(np.argmax(np.abs(pocket)))  # the wall E2 meets: x = +-half or y = +-half
    wall_normal = np.zeros(2)
    wall_normal[axis] = -np.sign(pocket[axis])  # into the arena
    away = np.array([wall_normal[1], -wall_normal[0]])  # along the wall, out of the obstacle
    if _clearance(pocket + 1e-3 * away, alpha) <= 0.0:
        away = -away
    into_pocket = (inward + away) / np.hypot(*(inward + away))
    headings = [
        _towards(pocket),
        lambda _: -away - 0.2 * wall_normal,  # sliding along the wall into the pocket
        lambda _: -wall_normal - 0.05 * away,  # into the wall beside the pocket
    ]
    for start_offset in (0.3, 3.0):
        start = pocket + start_offset * into_pocket
        for heading in headings:
            previous = start
            for position in _drive(game, start, heading, 30, "evader"):
                assert np.max(np.abs(position)) < half
                assert _clearance(position, alpha) > 0.0
                assert np.hypot(*(position - previous)) <= move + 9 * CONTACT_GAP
                previous = position


@pytest.mark.parametrize(
    "command",
    [[1.35e154, 0.0], [-1.7e308, 1.7e308], [3e-300, -1.7976931348623157e308], [1e200, 1e-200]],
)
def test_huge_finite_commands_move_at_full_speed(command):
    """Regression: x * x + y * y overflowed and [1.35e154, 0] did not move at all."""
    game = parallel_env()
    game.reset(options={"pursuer": (4.0, -1.0), "evader": (-1.0, 4.0)})
    _, _, _, _, infos = game.step({"pursuer": command, "evader": [0.0, 0.0]})
    moved = np.array(infos["pursuer"]["pursuer_position"]) - (4.0, -1.0)
    x, y = command
    largest = max(abs(x), abs(y))
    direction = np.array([x / largest, y / largest])  # the direction, without overflow
    np.testing.assert_allclose(moved, 0.05 * direction / np.hypot(*direction), atol=1e-15)


def test_an_integer_command_beyond_float_is_refused_by_name():
    game = parallel_env()
    game.reset(seed=0)
    with pytest.raises(ValueError, match=r"'pursuer'.*finite"):
        game.step({"pursuer": [10**400, 0], "evader": [0.0, 0.0]})


@pytest.mark.parametrize(
    "start",
    [(10.0, 0.0), (10.0, 10.0), (-10.0, -10.0), (3.0, -10.0), (-4.0, 10.0 - 0.5e-9), (0.0, 11.0)],
)
def test_starts_on_a_wall_or_within_contact_gap_of_it_are_refused(start):
    """Regression: an agent started on an arena corner was stuck for ever, one on a wall lost its
    first step. Starts keep CONTACT_GAP from the walls, as they do from the obstacle."""
    game = parallel_env()
    with pytest.raises(ValueError, match=r"'evader'.*on a wall or outside the arena"):
        game.reset(options={"pursuer": (4.0, 1.0), "evader": start})


@pytest.mark.parametrize("start", [(-1.0, 1e-12), (-3.0, 0.5e-9), (1e-10, 1e-10)])
def test_starts_within_contact_gap_of_the_obstacle_are_refused(start):
    game = parallel_env()
    with pytest.raises(ValueError, match=r"'evader'.*CONTACT_GAP.*obstacle"):
        game.reset(options={"pursuer": (4.0, 1.0), "evader": start})


@pytest.mark.parametrize(
    ("start", "away"),
    [
        ((10.0 - 2 * CONTACT_GAP, 3.0), (-1.0, 0.0)),
        ((10.0 - 2 * CONTACT_GAP, 10.0 - 2 * CONTACT_GAP), (-1.0, -1.0)),
        ((-3.0, 2 * CONTACT_GAP), (0.0, 1.0)),
    ],
)
def test_agents_started_just_off_a_surface_move_from_the_first_step(start, away):
    game = parallel_env(terminate_in_star=False, pursuer_distance=(1.0, 9.0))
    reach = 0.05 * 0.6
    heading = np.array(away) / np.hypot(*away)
    positions = np.array(list(_drive(game, start, lambda _: heading, 3, "evader")))
    expected = np.array(start) + reach * np.outer([1, 2, 3], heading)
    np.testing.assert_allclose(positions, expected, atol=1e-12)


def test_a_sight_line_cutting_the_obstacle_shallowly_is_blocked():
    """Regression: pymunk's polygon segment query skips a face the segment crosses by less than
    1e-5 along the face's normal, so a sight line from E1's side to just behind E1's line, 5e-6
    deep, was seen through the obstacle."""
    game = parallel_env()
    p, e = np.array([-3.0, 2e-6]), np.array([0.5, -4e-6])  # e in free space, below E1's line
    depth = _depth(p, e, math.pi / 2)
    assert 2 * LOS_TOLERANCE < depth < 1e-5
    assert not _env_sees(game, p, e)
    assert _env_sees(game, p, np.array([0.5, -0.2e-6]))  # within the tolerance: seen


def test_an_agent_pressing_into_a_wall_at_a_grazing_angle_slides_along_it():
    """The same blind spot for moves: a step 5e-6 into the wall was not seen by the cast."""
    game = parallel_env(terminate_in_star=False, max_cycles=100)
    reach = 0.05 * 0.6
    heading = np.array([-1.0, 5e-6 / reach])  # leftwards, 5e-6 per step into the top wall
    heading /= np.hypot(*heading)
    start = (3.0, 10.0 - 1e-5)
    positions = np.array(list(_drive(game, start, lambda _: heading, 20, "evader")))
    np.testing.assert_allclose(np.diff(positions[:, 0]), reach * heading[0], rtol=1e-9)
    assert np.all(positions[:, 1] < 10.0)
    np.testing.assert_allclose(positions[5:, 1], 10.0 - CONTACT_GAP, atol=1e-12)


@pytest.mark.parametrize("corner", [(-1, 1), (1, 1), (-1, -1), (1, -1)])
def test_agents_driven_into_the_arenas_corners_stay_in_the_arena(corner) -> None:
    """The four walls close the arena at its corners: both agents, started half a unit and a
    unit from a corner (all four are free space at corner angle 0.3) and driven out along
    either wall or across the corner for three seconds (far enough for both), stay inside
    [-half, half]^2 and end against the walls they are driven into, up to the observation's
    float32 rounding. A wall box cut short by its thickness would leave a gap at the corner,
    beyond the arena, where a move is refused: the agents would stick a step short of the wall."""
    sx, sy = corner
    for push in ((sx, 0.0), (0.0, sy), (sx, sy)):
        game = parallel_env(corner_angle=0.3)
        half = game.config.arena_half_width
        near = (sx * (half - 0.5), sy * (half - 0.5))
        game.reset(options={"pursuer": near, "evader": (sx * (half - 1.0), sy * (half - 1.0))})
        for _ in range(60):
            game.step({"pursuer": list(push), "evader": list(push)})
            assert game.agents  # both see each other, close together in one corner
            assert np.all(np.abs(game.state()[0:4]) <= 1.0), (push, game.state()[0:4] * half)
        driven = np.array([push[0] != 0.0, push[1] != 0.0] * 2)
        gap = half * (1.0 - np.abs(game.state()[0:4].astype(float)))
        assert np.all(gap[driven] <= 1e-5 * half), (push, gap)
