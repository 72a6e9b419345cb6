"""Many corner tracking games at once: `BatchedGame`, the physics of `corner_tracking_v1` in arrays.

## Description

N games of `corner_env.corner_tracking` (same physics, line of sight, rewards, outcomes,
observations and start distribution), stepped together: `step` takes an (N, 2) array of pursuer
commands and one of evader commands and returns (N, 10) observations, the pursuer's rewards and the
terminated and truncated flags of every game. Each game is reset on its own (`reset(games=...)`),
so a vector env can restart the games that ended while the others go on.

The pymunk env is the reference: its segment casts, point queries and sight test are
Chipmunk's (pymunk's Munk2D) polygon queries, and this module repeats them operation for
operation in float64 (Munk2D src/cpPolyShape.c, cpShape.c, cpSpaceQuery.c), in pymunk's units
(PYMUNK_SCALE times the world's), on the very polygons the env builds (`build_space`,
`sight_blocker`), then the env's `slide` and `_settle` on top (`corner_env.world`). So each
game follows the env's trajectory bit for bit, for every configuration GameConfig accepts and
moves of every length it allows (tests/test_batched.py checks it step by step, moves of 1e9
units in the largest arena included), Chipmunk's quirks included: a face that a cast crosses by
less than 1e-5 pymunk units along its normal is skipped, a cast that starts on a surface has no
normal, a point query's gradient within 1e-5 of a surface is the nearest face's normal. Where a
point is equally near two shapes, both take the first shape in the order pymunk's bounding-box
tree visits them. A cast that hits two shapes at exactly
the same point (straight into an arena corner) stops, as in pymunk, on the shape whose box the
tree meets first along that cast (the kernel rebuilds the tree as Chipmunk builds it, `_box_tree`,
and consults it only at such a tie). That is more than the last bit: the stops off the two walls
differ by about 1e-15, and a move from there back along the diagonal through the obstacle's tip
passes the tip from one of them and slides off it from the other, 0.1 to 10 units apart.

The kernel is plain Python over floats, compiled by numba when it is installed (the `train`
extra brings it) and run as it is otherwise: the same code either way, numba only makes it fast.
It uses only operations that IEEE 754 rounds exactly (no `math.hypot`: compiled, it is the C
library's, which can differ from Python's in the last bit), and the game's rules are
`corner_env.rules`' functions, compiled.

## Arguments

`BatchedGame(n_games, config=None, *, seed=None)`: `n_games` a whole number in
[1, MAX_GAMES]; `config` is a `GameConfig` (default: the game's defaults); `seed` (None or a
non-negative int) seeds the generator that draws the random starts (`reset(seed=...)` too).
`reset(games, configs=[...])` gives each reset game a game of its own, which it keeps until
another is given: a config that differs from `config` in the corner angle and the top speeds
(`corner_env.config.PER_GAME_FIELDS`; the steps, horizon, arena and start distances are every
game's). Each such game is its config's pymunk env step for step (tests/test_batched.py plays them
side by side with a new game drawn at every restart); games of `config` itself all read one
geometry, so they step as fast as an engine of one game; games each with a game of their own
step a little slower.

>>> import numpy as np
>>> from corner_env.batched import BatchedGame
>>> games = BatchedGame(3, seed=0)
>>> observations = games.reset()
>>> result = games.step(np.zeros((3, 2)), np.zeros((3, 2)))
>>> result.observations.shape, result.rewards.tolist()
((3, 10), [0.05, 0.05, 0.05])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields
from typing import Any, NamedTuple

import numpy as np
import pymunk
from numpy.typing import ArrayLike

from corner_env.config import CONTACT_GAP, PER_GAME_FIELDS, GameConfig
from corner_env.rules import (
    EVADER,
    OBSERVATION_SIZE,
    OUTCOMES,
    PURSUER,
    RUNNING,
    encode_observations,
    in_range,
    in_star,
    is_terminated,
    is_truncated,
    score_step,
    unseen_because,
)
from corner_env.starts import MAX_START_DRAWS, draw_positions, start_problem
from corner_env.world import (
    CAST_REACH,
    MAX_SLIDES,
    PYMUNK_SCALE,
    WALL_THICKNESS,
    build_space,
    sight_blocker,
)

try:
    import numba
except ImportError:  # the kernel runs as plain Python: the same results, much slower
    numba = None  # type: ignore[assignment]

__all__ = ["MAX_GAMES", "BatchedGame", "BatchedStep", "numba_enabled"]


# Munk2D's cpPolyShapeSegmentQuery skips a face when the cast's length along its normal is
# below this (its guard against dividing by almost zero).
FACE_PARALLEL = 10e-6
DBL_MIN = 2.2250738585072014e-308  # Chipmunk's CPFLOAT_MIN, added to lengths before dividing
# Chipmunk's distance (in pymunk's units) below which a point query's gradient is the nearest
# face's normal rather than the direction from the nearest point.
MAGIC_EPSILON = 1e-5
PLANE_FIELDS = 4  # v0x, v0y, nx, ny per face, as Chipmunk's cpSplittingPlane
# Games one engine steps at most: its arrays, the table of games that play a game of their own
# included (about 3 KB a game), then stay within a few GB.
MAX_GAMES = 10**6
# Candidate start pairs drawn at once for each game still without one (MAX_START_DRAWS in all,
# as the env tries before giving up).
START_CANDIDATES = 16
# A fraction of the longest cast: a point this much beyond a face's line is certainly beyond it,
# whatever the rounding of the sums that say so (about 1e-16 of the coordinates). The queries use
# it only to skip work whose answer is known.
MARGIN = 1e-9
# x * x + y * y and hypot(x, y) ** 2 differ by a few ulps; commands with a square length this far
# below 1 are certainly no longer than 1.
HYPOT_MARGIN = 1e-9
_python_hypot = np.frompyfunc(math.hypot, 2, 1)


def numba_enabled() -> bool:
    """Whether the kernel is compiled by numba (else it runs as plain Python)."""
    return numba is not None


def _kernel(function: Any) -> Any:
    """Compile `function` with numba where it is installed; nopython mode, cached on disk."""
    if numba is None:
        return function
    return numba.njit(cache=True)(function)


# The rules (`corner_env.rules`), compiled into the kernel: the env runs the same functions.
_in_range = _kernel(in_range)
_in_star = _kernel(in_star)
_score_step = _kernel(score_step)
_is_terminated = _kernel(is_terminated)
_is_truncated = _kernel(is_truncated)
_observe_all = _kernel(encode_observations)


class BatchedStep(NamedTuple):
    """What `BatchedGame.step` returns, one entry per game."""

    observations: np.ndarray
    """(N, 10) float32, the observation both agents get (the env's layout)."""
    rewards: np.ndarray
    """(N,) float64, the pursuer's reward; the evader's is 0.0 - this."""
    terminated: np.ndarray
    """(N,) bool: sight broken or the pursuer in S*."""
    truncated: np.ndarray
    """(N,) bool: the horizon reached without a termination."""


# --------------------------------------------------------------------------------------------
# The kernel: Chipmunk's polygon queries (Munk2D src/cpPolyShape.c, cpShape.c, cpSpaceQuery.c),
# repeated operation for operation; then the env's `slide` and `_settle` on top of them. Lengths
# are in pymunk's units inside the queries, in the world's outside, as in the env. `rules` holds
# the scalars of the game: RULE_HALF_WIDTH, RULE_REACH, RULE_CONTACT_GAP, RULE_MARGIN,
# RULE_SENSING_RANGE.

RULE_HALF_WIDTH, RULE_REACH, RULE_CONTACT_GAP, RULE_MARGIN, RULE_SENSING_RANGE = range(5)


@_kernel
def _point_query(planes: np.ndarray, shape: int, count: int, px: float, py: float) -> tuple:
    """PolyPointQuery with radius 0: (distance, nearest point x, y, gradient x, y).

    The distance is negative inside. As Chipmunk's: the nearest point is NaN when p lies on the
    surface (Chipmunk divides by the zero distance), and the gradient is the nearest face's
    normal within MAGIC_EPSILON of the surface, else the unit vector from the nearest point to p.
    """
    v0x, v0y = planes[shape, count - 1, 0], planes[shape, count - 1, 1]
    min_dist = math.inf
    min_dist_sq = math.inf
    closest_x = closest_y = 0.0
    normal_x = normal_y = 0.0
    outside = False
    for i in range(count):
        v1x, v1y, nx, ny = (
            planes[shape, i, 0],
            planes[shape, i, 1],
            planes[shape, i, 2],
            planes[shape, i, 3],
        )
        outside = outside or (nx * (px - v1x) + ny * (py - v1y) > 0.0)
        # cpClosetPointOnSegment(p, v0, v1), with cpfclamp01
        delta_x, delta_y = v0x - v1x, v0y - v1y
        t = (delta_x * (px - v1x) + delta_y * (py - v1y)) / (delta_x * delta_x + delta_y * delta_y)
        t = t if t < 1.0 else 1.0  # cpfmin(t, 1)
        t = 0.0 if 0.0 > t else t  # cpfmax(0, t)
        qx, qy = v1x + delta_x * t, v1y + delta_y * t
        gap_x, gap_y = px - qx, py - qy
        dist_sq = gap_x * gap_x + gap_y * gap_y
        if dist_sq < min_dist_sq:
            min_dist_sq = dist_sq
            dist = math.sqrt(dist_sq)
            if dist < min_dist:
                min_dist = dist
                closest_x, closest_y = qx, qy
                normal_x, normal_y = nx, ny
        v0x, v0y = v1x, v1y
    distance = min_dist if outside else -min_dist
    if min_dist > MAGIC_EPSILON:
        inverse = 1.0 / distance
        return (
            distance,
            closest_x,
            closest_y,
            (px - closest_x) * inverse,
            (py - closest_y) * inverse,
        )
    if distance == 0.0:  # Chipmunk: closest + (p - closest) / 0 * radius 0, a NaN
        closest_x = closest_y = math.nan
    return distance, closest_x, closest_y, normal_x, normal_y


@_kernel
def _beyond(planes: np.ndarray, shape: int, count: int, px: float, py: float) -> float:
    """How far p lies beyond the farthest of the polygon's face lines (negative inside)."""
    farthest = -math.inf
    for i in range(count):
        nx, ny = planes[shape, i, 2], planes[shape, i, 3]
        farthest = max(
            farthest, px * nx + py * ny - (planes[shape, i, 0] * nx + planes[shape, i, 1] * ny)
        )
    return farthest


@_kernel
def _segment_query(
    planes: np.ndarray,
    shape: int,
    count: int,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    margin: float,
) -> tuple:
    """cpShapeSegmentQuery of one polygon, radius 0: (hit, alpha, point x, y, normal x, y).

    `margin` (pymunk units, far above the rounding of these sums) only saves work: where both
    ends lie beyond one face's line by more than it, Chipmunk's answer is a miss, and where the
    start lies beyond one, Chipmunk's start-point test (distance <= 0) fails; both are then
    known without computing them.
    """
    start_beyond = -math.inf
    for i in range(count):
        nx, ny = planes[shape, i, 2], planes[shape, i, 3]
        v0n = planes[shape, i, 0] * nx + planes[shape, i, 1] * ny
        a_beyond = ax * nx + ay * ny - v0n
        if a_beyond > margin and bx * nx + by * ny - v0n > margin:
            return False, 1.0, bx, by, 0.0, 0.0
        start_beyond = max(start_beyond, a_beyond)
    if start_beyond <= margin:
        distance, qx, qy, _, _ = _point_query(planes, shape, count, ax, ay)
        if distance <= 0.0:  # the cast starts on or in the shape
            sx, sy = ax - qx, ay - qy
            inverse = 1.0 / (math.sqrt(sx * sx + sy * sy) + DBL_MIN)
            return True, 0.0, bx, by, sx * inverse, sy * inverse
    hit = False
    alpha, hx, hy, hit_nx, hit_ny = 1.0, bx, by, 0.0, 0.0
    for i in range(count):
        v0x, v0y, nx, ny = (
            planes[shape, i, 0],
            planes[shape, i, 1],
            planes[shape, i, 2],
            planes[shape, i, 3],
        )
        an = ax * nx + ay * ny
        d = an - (v0x * nx + v0y * ny) - 0.0
        if d < 0.0:
            continue
        bn = bx * nx + by * ny
        if an - bn < FACE_PARALLEL and an - bn > -FACE_PARALLEL:
            continue
        t = d / (an - bn)
        if t < 0.0 or 1.0 < t:
            continue
        point_x = ax * (1.0 - t) + bx * t
        point_y = ay * (1.0 - t) + by * t
        along = nx * point_y - ny * point_x
        j = (i - 1 + count) % count
        along_min = nx * planes[shape, j, 1] - ny * planes[shape, j, 0]
        along_max = nx * v0y - ny * v0x
        if along_min <= along and along <= along_max:  # the last face that passes wins
            hit = True
            alpha, hx, hy, hit_nx, hit_ny = t, point_x, point_y, nx, ny
    return hit, alpha, hx, hy, hit_nx, hit_ny


@_kernel
def _box_segment_query(box: np.ndarray, ax: float, ay: float, bx: float, by: float) -> float:
    """cpBBSegmentQuery: the fraction along the segment at which it enters `box` (left, bottom,
    right, top), 0 if it starts inside, infinity if it misses it."""
    delta_x, delta_y = bx - ax, by - ay
    t_min, t_max = -math.inf, math.inf
    if delta_x == 0.0:
        if ax < box[0] or box[2] < ax:
            return math.inf
    else:
        t1, t2 = (box[0] - ax) / delta_x, (box[2] - ax) / delta_x
        near, far = (t1 if t1 < t2 else t2), (t1 if t1 > t2 else t2)  # cpfmin, cpfmax
        t_min, t_max = (t_min if t_min > near else near), (t_max if t_max < far else far)
    if delta_y == 0.0:
        if ay < box[1] or box[3] < ay:
            return math.inf
    else:
        t1, t2 = (box[1] - ay) / delta_y, (box[3] - ay) / delta_y
        near, far = (t1 if t1 < t2 else t2), (t1 if t1 > t2 else t2)
        t_min, t_max = (t_min if t_min > near else near), (t_max if t_max < far else far)
    if t_min <= t_max and 0.0 <= t_max and t_min <= 1.0:
        return t_min if t_min > 0.0 else 0.0
    return math.inf


@_kernel
def _visited_before(
    splits: np.ndarray, s: int, other: int, ax: float, ay: float, bx: float, by: float
) -> bool:
    """Whether pymunk's bounding-box tree, walking along the segment, reaches shape s (a table
    index) before shape `other` (its game's index): at the node where their paths part, the
    tree takes first the child whose box the segment enters first, B where both tie (Munk2D
    cpBBTree.c SubtreeSegmentQuery), and finishes it before the other. (The tree also skips a
    child whose box the segment enters no earlier than the best hit so far: that could skip the
    first of two tied shapes only where a third is hit within rounding of the same alpha.)"""
    t_own = _box_segment_query(splits[s, other, 0:4], ax, ay, bx, by)
    t_other = _box_segment_query(splits[s, other, 4:8], ax, ay, bx, by)
    if splits[s, other, 8] == 1.0:  # s under child A: first if t_A < t_B
        return t_own < t_other
    return not t_other < t_own


@_kernel
def _segment_query_first(
    planes: np.ndarray,
    counts: np.ndarray,
    boxes: np.ndarray,
    splits: np.ndarray,
    first: int,
    last: int,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    margin: float,
) -> tuple:
    """cpSpaceSegmentQueryFirst, radius 0: the hit of smallest alpha < 1 over the shapes
    first, ..., last - 1 of the table (one game's); of two hit at the same alpha (a cast into
    the point where two shapes meet), the one pymunk's tree visits first (`_visited_before`),
    which keeps its hit: Chipmunk takes a later shape's only at a strictly smaller alpha.

    A shape whose bounding box lies more than `margin` off the segment's can neither be hit nor
    hold the start, so it is skipped unasked (pymunk's tree skips it too).
    """
    found = False
    best, hx, hy, hit_nx, hit_ny = 1.0, bx, by, 0.0, 0.0
    best_shape = first
    low_x, high_x = min(ax, bx) - margin, max(ax, bx) + margin
    low_y, high_y = min(ay, by) - margin, max(ay, by) + margin
    for s in range(first, last):
        if (
            high_x < boxes[s, 0]
            or low_x > boxes[s, 2]
            or high_y < boxes[s, 1]
            or low_y > boxes[s, 3]
        ):
            continue
        hit, alpha, px, py, nx, ny = _segment_query(planes, s, counts[s], ax, ay, bx, by, margin)
        if hit and (
            alpha < best
            or (
                found
                and alpha == best
                and _visited_before(splits, s, best_shape - first, ax, ay, bx, by)
            )
        ):
            found = True
            best, hx, hy, hit_nx, hit_ny = alpha, px, py, nx, ny
            best_shape = s
    return found, hx, hy, hit_nx, hit_ny


@_kernel
def _point_query_nearest(
    planes: np.ndarray,
    counts: np.ndarray,
    boxes: np.ndarray,
    first: int,
    last: int,
    px: float,
    py: float,
    within: float,
    margin: float,
) -> tuple:
    """cpSpacePointQueryNearest(p, within): (found, distance, gradient x, y) of the nearest of
    the shapes first, ..., last - 1 closer than `within` (or around p, a negative distance).
    Shapes whose bounding box
    misses the query's box are skipped, as the spatial index skips them, and so are shapes
    whose face lines p lies beyond by more than `within + margin` (none of them can be nearer)."""
    found = False
    best, gradient_x, gradient_y = within, 0.0, 0.0
    left, bottom, right, top = px - within, py - within, px + within, py + within
    for s in range(first, last):
        # cpBBIntersects(query box, shape box)
        if not (
            left <= boxes[s, 2]
            and boxes[s, 0] <= right
            and bottom <= boxes[s, 3]
            and boxes[s, 1] <= top
        ):
            continue
        if _beyond(planes, s, counts[s], px, py) > within + margin:
            continue
        distance, _, _, gx, gy = _point_query(planes, s, counts[s], px, py)
        if distance < best:
            found = True
            best, gradient_x, gradient_y = distance, gx, gy
    return found, best, gradient_x, gradient_y


@_kernel
def _settle(
    planes: np.ndarray,
    counts: np.ndarray,
    boxes: np.ndarray,
    first: int,
    last: int,
    rules: np.ndarray,
    x: float,
    y: float,
) -> tuple:
    """world._settle: (ok, x, y), the place an agent may stop at or near (x, y)."""
    gap, margin = rules[RULE_CONTACT_GAP], rules[RULE_MARGIN]
    probe = 0.5 * gap * PYMUNK_SCALE
    found, distance, gx, gy = _point_query_nearest(
        planes, counts, boxes, first, last, x * PYMUNK_SCALE, y * PYMUNK_SCALE, probe, margin
    )
    if found:
        depth = -distance / PYMUNK_SCALE  # positive inside the shape
        if depth > gap:
            return False, x, y
        push = gap + depth
        x, y = x + push * gx, y + push * gy
        again = _point_query_nearest(
            planes, counts, boxes, first, last, x * PYMUNK_SCALE, y * PYMUNK_SCALE, probe, margin
        )
        if again[0]:
            return False, x, y
    return max(abs(x), abs(y)) < rules[RULE_HALF_WIDTH], x, y  # False for NaN too


@_kernel
def _slide(
    planes: np.ndarray,
    counts: np.ndarray,
    boxes: np.ndarray,
    splits: np.ndarray,
    first: int,
    last: int,
    rules: np.ndarray,
    x: float,
    y: float,
    dx: float,
    dy: float,
) -> tuple:
    """world.slide: where a point agent at (x, y) ends when it tries to move by
    (dx, dy), sliding along what it runs into, each stop placed by `_settle` (see there)."""
    gap, reach, margin = rules[RULE_CONTACT_GAP], rules[RULE_REACH], rules[RULE_MARGIN]
    for _ in range(MAX_SLIDES):
        length = math.sqrt(dx * dx + dy * dy)  # as world.slide: not hypot, see there
        if length == 0.0:
            break
        shorten = min(1.0, reach / length)
        hit, hx, hy, nx, ny = _segment_query_first(
            planes,
            counts,
            boxes,
            splits,
            first,
            last,
            x * PYMUNK_SCALE,
            y * PYMUNK_SCALE,
            (x + dx * shorten) * PYMUNK_SCALE,
            (y + dy * shorten) * PYMUNK_SCALE,
            margin,
        )
        if not hit:
            ok, end_x, end_y = _settle(planes, counts, boxes, first, last, rules, x + dx, y + dy)
            if ok:
                x, y = end_x, end_y
            break
        hx, hy = hx / PYMUNK_SCALE, hy / PYMUNK_SCALE
        ok, stop_x, stop_y = _settle(
            planes, counts, boxes, first, last, rules, hx + gap * nx, hy + gap * ny
        )
        if not ok:  # also a NaN normal: the cast began on a surface
            break
        rest_x, rest_y = x + dx - hx, y + dy - hy
        into = rest_x * nx + rest_y * ny
        into = into if into < 0.0 else 0.0  # Python's min(0.0, into)
        x, y = stop_x, stop_y
        dx, dy = rest_x - into * nx, rest_y - into * ny
    return x, y


@_kernel
def _sees(
    blockers: np.ndarray,
    blocker_counts: np.ndarray,
    row: int,
    rules: np.ndarray,
    px: float,
    py: float,
    ex: float,
    ey: float,
) -> bool:
    """The env's `_sees` in the game of table row `row`: the evader within the sensing range and
    the sight line missing the obstacle shrunk by LOS_TOLERANCE (the query in pymunk's units, as
    the env's)."""
    if not _in_range(px, py, ex, ey, rules[RULE_SENSING_RANGE]):
        return False
    scale = PYMUNK_SCALE
    hit = _segment_query(
        blockers,
        row,
        blocker_counts[row],
        px * scale,
        py * scale,
        ex * scale,
        ey * scale,
        rules[RULE_MARGIN],
    )[0]
    return not hit


@_kernel
def _sees_all(
    blockers: np.ndarray,
    blocker_counts: np.ndarray,
    rules: np.ndarray,
    pursuer: np.ndarray,
    evader: np.ndarray,
) -> np.ndarray:
    """`_sees` in the game of table row 0 for each row of the (m, 2) arrays `pursuer`, `evader`."""
    visible = np.empty(pursuer.shape[0], dtype=np.bool_)
    for k in range(pursuer.shape[0]):
        visible[k] = _sees(
            blockers,
            blocker_counts,
            0,
            rules,
            pursuer[k, 0],
            pursuer[k, 1],
            evader[k, 0],
            evader[k, 1],
        )
    return visible


@_kernel
def _move_all(
    planes: np.ndarray,
    counts: np.ndarray,
    boxes: np.ndarray,
    splits: np.ndarray,
    shapes: int,
    blockers: np.ndarray,
    blocker_counts: np.ndarray,
    rules: np.ndarray,
    rows: np.ndarray,
    positions: np.ndarray,
    moves: np.ndarray,
    los: np.ndarray,
) -> None:
    """One step of every game, in place: positions (N, 2 agents, 2) slide by `moves` (same
    shape), as the env moves its agents, and `los` gets the new line of sight; game g plays the
    geometry of table row rows[g] (its shapes rows[g] * shapes, ... in the planes)."""
    for game in range(positions.shape[0]):
        row = rows[game]
        first = row * shapes
        for agent in range(2):
            positions[game, agent, 0], positions[game, agent, 1] = _slide(
                planes,
                counts,
                boxes,
                splits,
                first,
                first + shapes,
                rules,
                positions[game, agent, 0],
                positions[game, agent, 1],
                moves[game, agent, 0],
                moves[game, agent, 1],
            )
        los[game] = _sees(
            blockers,
            blocker_counts,
            row,
            rules,
            positions[game, 0, 0],
            positions[game, 0, 1],
            positions[game, 1, 0],
            positions[game, 1, 1],
        )


@_kernel
def _score_all(
    positions: np.ndarray,
    steps: np.ndarray,
    los: np.ndarray,
    outcome: np.ndarray,
    rewards: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    rows: np.ndarray,
    star_sin: np.ndarray,
    star_cos: np.ndarray,
    terminate_in_star: bool,
    dt: float,
    max_cycles: int,
) -> None:
    """`rules.score_step` of the step just made, every game, in place (as raw_env.step); game
    g's S* is that of table row rows[g] (sin and cos of its corner angle)."""
    for game in range(positions.shape[0]):
        steps[game] += 1
        row = rows[game]
        pursuer_in_star = _in_star(
            positions[game, 0, 0], positions[game, 0, 1], star_sin[row], star_cos[row]
        )
        rewards[game], code = _score_step(
            los[game], pursuer_in_star, terminate_in_star, steps[game], max_cycles, dt
        )
        outcome[game] = code
        terminated[game] = _is_terminated(code)
        truncated[game] = _is_truncated(code)


# --------------------------------------------------------------------------------------------
# The geometry, read from the polygons the env itself builds


def _planes(vertices: list[tuple[float, float]]) -> np.ndarray:
    """Chipmunk's splitting planes of a polygon (SetVerts): each vertex with the outward normal
    of the face that ends at it, normalised as cpvnormalize does."""
    count = len(vertices)
    planes = np.empty((count, PLANE_FIELDS))
    for i in range(count):
        ax, ay = vertices[(i - 1 + count) % count]
        bx, by = vertices[i]
        vx, vy = by - ay, -(bx - ax)  # cpvrperp(b - a)
        inverse = 1.0 / (math.sqrt(vx * vx + vy * vy) + DBL_MIN)
        planes[i] = (bx, by, vx * inverse, vy * inverse)
    return planes


class _Node:
    """A node of Chipmunk's bounding-box tree: a leaf (a shape) or two children, A and B."""

    __slots__ = ("a", "b", "box", "parent", "shape")

    def __init__(self, box: tuple, shape: Any = None, a: Any = None, b: Any = None) -> None:
        self.box, self.shape, self.a, self.b = box, shape, a, b
        self.parent: Any = None  # a _Node; None at the root


def _box_tree(space: pymunk.Space) -> _Node:
    """The bounding-box tree of the space's static shapes, built as Chipmunk builds it: each
    shape inserted in the order it was added (Munk2D cpBBTree.c SubtreeInsert, NodeNew,
    cpBBMerge, cpBBArea, cpBBMergedArea, cpBBProximity; boxes in pymunk's units)."""

    def merge(a: tuple, b: tuple) -> tuple:  # cpfmin, cpfmax: (a < b) ? a : b and (a > b) ? a : b
        return (
            a[0] if a[0] < b[0] else b[0],
            a[1] if a[1] < b[1] else b[1],
            a[2] if a[2] > b[2] else b[2],
            a[3] if a[3] > b[3] else b[3],
        )

    def area(box: tuple) -> float:
        return (box[2] - box[0]) * (box[3] - box[1])

    def proximity(a: tuple, b: tuple) -> float:
        return abs(a[0] + a[2] - b[0] - b[2]) + abs(a[1] + a[3] - b[1] - b[3])

    def join(a: _Node, b: _Node) -> _Node:  # NodeNew(tree, a, b)
        node = _Node(merge(a.box, b.box), None, a, b)
        a.parent = b.parent = node
        return node

    root: _Node | None = None
    for shape in space.shapes:
        leaf = _Node((shape.bb.left, shape.bb.bottom, shape.bb.right, shape.bb.top), shape)
        if root is None:
            root = leaf
            continue
        if root.shape is not None:
            root = join(leaf, root)
            continue
        node = root
        while node.shape is None:
            cost_a = area(node.b.box) + area(merge(node.a.box, leaf.box))
            cost_b = area(node.a.box) + area(merge(node.b.box, leaf.box))
            if cost_a == cost_b:
                cost_a, cost_b = proximity(node.a.box, leaf.box), proximity(node.b.box, leaf.box)
            node = node.b if cost_b < cost_a else node.a
        parent = node.parent
        joined = join(leaf, node)
        joined.parent = parent
        if parent.a is node:
            parent.a = joined
        else:
            parent.b = joined
        while parent is not None:
            parent.box = merge(parent.box, leaf.box)
            parent = parent.parent
    assert root is not None
    return root


def _splits(root: _Node, shapes: list) -> np.ndarray:
    """For each two shapes i, j (indices into `shapes`), where the tree's paths to them part:
    splits[i, j] is the box of the child above i, that of the child above j, and 1.0 if i's is
    child A (else 0.0); what `_visited_before` reads."""
    index = {id(shape): k for k, shape in enumerate(shapes)}
    splits = np.zeros((len(shapes), len(shapes), 2 * 4 + 1))
    order = []

    def walk(node: _Node) -> list[int]:
        if node.shape is not None:
            order.append(index[id(node.shape)])
            return [order[-1]]
        under_a, under_b = walk(node.a), walk(node.b)
        for i in under_a:
            for j in under_b:
                splits[i, j] = (*node.a.box, *node.b.box, 1.0)
                splits[j, i] = (*node.b.box, *node.a.box, 0.0)
        return under_a + under_b

    walk(root)
    # The box query's order is this tree's, leaf by leaf, A before B (SubtreeQuery): the tree
    # built here is pymunk's, or it is not the one `_visited_before` assumes.
    if order != list(range(len(shapes))):
        raise RuntimeError("pymunk's bounding-box tree is not the one corner_env.batched models")
    return splits


class _Geometry(NamedTuple):
    planes: np.ndarray  # (shapes, most faces, 4), padded
    counts: np.ndarray  # (shapes,) faces of each
    boxes: np.ndarray  # (shapes, 4) bounding boxes: left, bottom, right, top
    splits: np.ndarray  # (shapes, shapes, 9) where pymunk's tree parts them (see `_splits`)
    blocker: np.ndarray  # (1, faces, 4) the sight blocker's planes, one shape
    rules: np.ndarray  # the game's scalars, indexed by the RULE_ constants


def _geometry(config: GameConfig) -> _Geometry:
    """The obstacle, the walls and the sight blocker of the env with this config, as planes in
    pymunk's units (PYMUNK_SCALE times the world's), read from the very shapes the env builds."""
    space = build_space(config)
    # The order pymunk's bounding-box tree visits its shapes in a point query (a box query over
    # everything walks the same tree the same way): where two shapes are equally near, the
    # first visited gives the nudge's direction, here as there.
    everything = pymunk.BB(-math.inf, -math.inf, math.inf, math.inf)
    shapes = space.bb_query(everything, pymunk.ShapeFilter())
    tables = [_planes([(v.x, v.y) for v in shape.get_vertices()]) for shape in shapes]
    most = max(len(table) for table in tables)
    planes = np.zeros((len(tables), most, PLANE_FIELDS))
    for s, table in enumerate(tables):
        planes[s, : len(table)] = table
    counts = np.array([len(table) for table in tables], dtype=np.int64)
    boxes = np.array([(s.bb.left, s.bb.bottom, s.bb.right, s.bb.top) for s in shapes])
    splits = _splits(_box_tree(space), shapes)
    blocker = _planes([(v.x, v.y) for v in sight_blocker(config).get_vertices()])[None]
    reach = CAST_REACH * (config.arena_half_width + WALL_THICKNESS)
    rules = np.empty(5)
    rules[RULE_HALF_WIDTH] = config.arena_half_width
    rules[RULE_REACH] = reach
    rules[RULE_CONTACT_GAP] = CONTACT_GAP
    rules[RULE_MARGIN] = MARGIN * reach * PYMUNK_SCALE
    rules[RULE_SENSING_RANGE] = config.sensing_range
    return _Geometry(planes, counts, boxes, splits, blocker, rules)


class _Table:
    """The games' geometries in the arrays the kernel reads, a row per game played: each row's
    shapes (`shapes` of them, consecutive in `planes`, `counts`, `boxes`, `splits`, in pymunk's
    order), its sight blocker, the sine and cosine of its corner angle (S*) and its top speeds.
    Row 0 is the engine's own config; row 1 + g is game g's own game where it plays another (so
    the table's size is bounded, and games of the engine's config all read one row, as before)."""

    def __init__(self, geometry: _Geometry, config: GameConfig) -> None:
        self.shapes = int(geometry.counts.shape[0])
        self.planes = geometry.planes.copy()
        self.counts = geometry.counts.copy()
        self.boxes = geometry.boxes.copy()
        self.splits = geometry.splits.copy()
        self.blockers = geometry.blocker.copy()
        self.blocker_counts = np.array([geometry.blocker.shape[1]], dtype=np.int64)
        self.star_sin = np.array([math.sin(config.corner_angle)])
        self.star_cos = np.array([math.cos(config.corner_angle)])
        self.speeds = np.array([[config.pursuer_speed, config.evader_speed]])

    @property
    def rows(self) -> int:
        return int(self.blocker_counts.shape[0])

    def grow(self, rows: int) -> None:
        """Room for `rows` rows (the new ones empty until stored)."""
        more = rows - self.rows
        if more <= 0:
            return

        def extend(array: np.ndarray, per_row: int = 1) -> np.ndarray:
            blank = np.zeros((more * per_row, *array.shape[1:]), dtype=array.dtype)
            return np.concatenate([array, blank])

        self.planes = extend(self.planes, self.shapes)
        self.counts = extend(self.counts, self.shapes)
        self.boxes = extend(self.boxes, self.shapes)
        self.splits = extend(self.splits, self.shapes)
        self.blockers = extend(self.blockers)
        self.blocker_counts = extend(self.blocker_counts)
        self.star_sin, self.star_cos = extend(self.star_sin), extend(self.star_cos)
        self.speeds = extend(self.speeds)

    def geometry(self, row: int, rules: np.ndarray) -> _Geometry:
        """Row `row` as a `_Geometry` (views of the table), what `store` was given."""
        shapes = slice(row * self.shapes, (row + 1) * self.shapes)
        counts = self.counts[shapes]
        planes = self.planes[shapes, : int(counts.max())]
        blocker = self.blockers[row : row + 1, : int(self.blocker_counts[row])]
        return _Geometry(planes, counts, self.boxes[shapes], self.splits[shapes], blocker, rules)

    def store(self, row: int, geometry: _Geometry, config: GameConfig) -> None:
        """Row `row` becomes `config`'s game (`geometry` is `_geometry(config)`)."""
        faces = max(geometry.planes.shape[1], geometry.blocker.shape[1])
        if faces > self.planes.shape[1]:  # a polygon with more faces: pad every row to it
            pad = faces - self.planes.shape[1]
            self.planes = np.pad(self.planes, ((0, 0), (0, pad), (0, 0)))
        if faces > self.blockers.shape[1]:
            pad = faces - self.blockers.shape[1]
            self.blockers = np.pad(self.blockers, ((0, 0), (0, pad), (0, 0)))
        shapes = slice(row * self.shapes, (row + 1) * self.shapes)
        self.planes[shapes] = 0.0
        self.planes[shapes, : geometry.planes.shape[1]] = geometry.planes
        self.counts[shapes] = geometry.counts
        self.boxes[shapes] = geometry.boxes
        self.splits[shapes] = geometry.splits
        self.blockers[row] = 0.0
        self.blockers[row, : geometry.blocker.shape[1]] = geometry.blocker[0]
        self.blocker_counts[row] = geometry.blocker.shape[1]
        self.star_sin[row] = math.sin(config.corner_angle)
        self.star_cos[row] = math.cos(config.corner_angle)
        self.speeds[row] = (config.pursuer_speed, config.evader_speed)


# --------------------------------------------------------------------------------------------
# The engine


class BatchState:
    """What every batch of games keeps, one row per game, and shows as read-only views: the
    state of `BatchedGame` and of `corner_env.pymunk_games.PymunkGames` alike. Its constructor
    checks `n_games`, `config` and `seed` as both take them."""

    def __init__(self, n_games: int, config: GameConfig | None, seed: int | None) -> None:
        if (
            isinstance(n_games, bool)
            or not isinstance(n_games, (int, np.integer))
            or not 1 <= n_games <= MAX_GAMES
        ):
            raise ValueError(f"n_games must be a whole number in [1, {MAX_GAMES}], got {n_games!r}")
        _check_seed(seed)
        if config is not None and not isinstance(config, GameConfig):
            raise ValueError(f"config must be a GameConfig or None, got {config!r}")
        self._config = config if config is not None else GameConfig()
        n = self._n = int(n_games)
        self._configs = [self._config] * n  # each game's GameConfig
        self._positions = np.zeros((n, 2, 2))  # game, agent (pursuer, evader), x / y
        self._starts = np.zeros((n, 2, 2))
        self._steps = np.zeros(n, dtype=np.int64)
        self._los = np.ones(n, dtype=bool)
        self._outcome = np.zeros(n, dtype=np.int8)
        self._was_reset = np.zeros(n, dtype=bool)

    @property
    def configs(self) -> tuple[GameConfig, ...]:
        """The `GameConfig` each game plays, one per game."""
        return tuple(self._configs)

    @property
    def n_games(self) -> int:
        """How many games are stepped at once."""
        return self._n

    @property
    def pursuer(self) -> np.ndarray:
        """(N, 2) pursuer positions, world coordinates."""
        return _read_only(self._positions[:, 0])

    @property
    def evader(self) -> np.ndarray:
        """(N, 2) evader positions, world coordinates."""
        return _read_only(self._positions[:, 1])

    @property
    def pursuer_start(self) -> np.ndarray:
        """(N, 2) pursuer start positions."""
        return _read_only(self._starts[:, 0])

    @property
    def evader_start(self) -> np.ndarray:
        """(N, 2) evader start positions."""
        return _read_only(self._starts[:, 1])

    @property
    def steps(self) -> np.ndarray:
        """(N,) steps since each game's reset."""
        return _read_only(self._steps)

    @property
    def los(self) -> np.ndarray:
        """(N,) line of sight after each game's last step (True after a reset)."""
        return _read_only(self._los)

    @property
    def outcome(self) -> np.ndarray:
        """(N,) outcome codes, indices into `OUTCOMES` (0, None, while the game runs)."""
        return _read_only(self._outcome)

    @property
    def running(self) -> np.ndarray:
        """(N,) whether each game has been reset and has not ended since."""
        return self._was_reset & (self._outcome == RUNNING)


class BatchedGame(BatchState):
    """N games of corner tracking in arrays, stepped at once; see the module docstring.

    State, one row per game (read-only views; change it through `reset` and `step`):
    `pursuer`, `evader`, `pursuer_start`, `evader_start` ((N, 2) world positions), `steps`
    (steps since the game's reset), `los` (line of sight after the last step) and `outcome`
    (an index into `OUTCOMES`: 0 while the game runs).
    """

    def __init__(
        self, n_games: int, config: GameConfig | None = None, *, seed: int | None = None
    ) -> None:
        super().__init__(n_games, config, seed)
        self._geometry = _geometry(self._config)
        self._table = _Table(self._geometry, self._config)
        self._rows = np.zeros(self._n, dtype=np.int64)  # each game's row of the table
        self._rng = np.random.default_rng(seed)

    @property
    def config(self) -> GameConfig:
        """The engine's game: every game's until a `reset(configs=...)` gives one another
        corner angle or other speeds; the other parameters are every game's for good."""
        return self._config

    def reset(
        self,
        games: ArrayLike | None = None,
        *,
        seed: int | None = None,
        pursuer: ArrayLike | None = None,
        evader: ArrayLike | None = None,
        configs: Sequence[GameConfig] | None = None,
    ) -> np.ndarray:
        """Start new episodes in `games` (indices or a boolean mask; all games if None).

        `pursuer` and `evader` ((k, 2) world positions, one row per reset game) fix the starts as
        the env's reset options do; without them (or for the one left out) the starts are drawn
        from the env's distribution with this engine's generator, reseeded by `seed`. `configs`
        (one `GameConfig` per reset game) gives each its game from this reset on, a pymunk env
        built with it the game's twin; it may differ from the engine's `config` in PER_GAME_FIELDS
        (corner angle, speeds) only. Without it a game keeps the game it had. Games of one
        config draw their starts together, in the order the configs first appear. A bad start
        or config raises ValueError naming the game, and nothing changes. Returns the
        observations of all games, (N, 10).
        """
        _check_seed(seed)
        index = game_index(games, self._n)
        new_configs = checked_configs(configs, index, self._config, self._configs)
        groups, geometries = self._group(index, new_configs)
        given_pursuer = self._given(PURSUER, pursuer, index, new_configs)
        given_evader = self._given(EVADER, evader, index, new_configs)
        if given_pursuer is not None and given_evader is not None:
            visible = np.empty(len(index), dtype=bool)
            for config, ks in groups.items():
                visible[ks] = self._sees(given_pursuer[ks], given_evader[ks], geometries[config])
            if not visible.all():
                k = int(np.flatnonzero(~visible)[0])
                pursuer_k = (float(given_pursuer[k, 0]), float(given_pursuer[k, 1]))
                evader_k = (float(given_evader[k, 0]), float(given_evader[k, 1]))
                raise ValueError(
                    f"game {int(index[k])}: pursuer {tuple(given_pursuer[k].tolist())} and "
                    f"evader {tuple(given_evader[k].tolist())} do not see each other ("
                    f"{unseen_because(pursuer_k, evader_k, self._config.sensing_range)})"
                )
        generator = self._rng
        saved = generator.bit_generator.state
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        starts = np.empty((len(index), 2, 2))
        try:
            for config, ks in groups.items():
                starts[ks] = self._draw_starts(
                    len(ks),
                    None if given_pursuer is None else given_pursuer[ks],
                    None if given_evader is None else given_evader[ks],
                    config,
                    geometries[config],
                )
        except ValueError:  # no random start found: the games stay as they were, generator too
            self._rng = generator
            generator.bit_generator.state = saved
            raise
        for config, ks in groups.items():
            self._adopt(index[ks], config, geometries[config])
        self._positions[index] = starts
        self._starts[index] = starts
        self._steps[index] = 0
        self._los[index] = True
        self._outcome[index] = RUNNING
        self._was_reset[index] = True
        return self.observations()

    def step(self, pursuer_actions: ArrayLike, evader_actions: ArrayLike) -> BatchedStep:
        """Move both agents of every game for dt with the commanded velocities, score the step.

        Each action array is (N, 2), velocities as fractions of top speed (longer than 1 scaled
        to 1), as the env's actions. Every game must be running; a game that has ended needs a
        `reset` first. Bad input raises ValueError naming the game and agent, and nothing moves.
        """
        not_running = np.flatnonzero(~self.running)
        if not_running.size:
            game = int(not_running[0])
            state = "was never reset" if not self._was_reset[game] else "is over"
            raise ValueError(f"game {game} {state}; reset it before stepping")
        dt = self._config.dt
        moves = np.empty((self._n, 2, 2))
        moves[:, 0] = _commands(PURSUER, pursuer_actions, self._n)
        moves[:, 1] = _commands(EVADER, evader_actions, self._n)
        # As the env: each top speed times dt first, then the command times that.
        reach = self._table.speeds[self._rows] * dt
        moves[:, 0] *= reach[:, 0, None]
        moves[:, 1] *= reach[:, 1, None]
        config, table = self._config, self._table
        _move_all(
            table.planes,
            table.counts,
            table.boxes,
            table.splits,
            table.shapes,
            table.blockers,
            table.blocker_counts,
            self._geometry.rules,
            self._rows,
            self._positions,
            moves,
            self._los,
        )
        n = self._n
        rewards = np.empty(n)
        terminated = np.empty(n, dtype=bool)
        truncated = np.empty(n, dtype=bool)
        _score_all(
            self._positions,
            self._steps,
            self._los,
            self._outcome,
            rewards,
            terminated,
            truncated,
            self._rows,
            table.star_sin,
            table.star_cos,
            config.terminate_in_star,
            config.dt,
            config.max_cycles,
        )
        return BatchedStep(self.observations(), rewards, terminated, truncated)

    def observations(self) -> np.ndarray:
        """(N, 10) float32: each game's observation, laid out as the env's (module table there)."""
        observations = np.empty((self._n, OBSERVATION_SIZE), dtype=np.float32)
        _observe_all(
            self._positions,
            self._starts,
            self._steps,
            self._los,
            1.0 / self._config.arena_half_width,
            self._config.max_cycles,
            observations,
        )
        return observations

    def infos(self, games: ArrayLike | None = None) -> list[dict[str, Any]]:
        """The env's info dict of each game in `games` (all if None), as plain Python values."""
        index = game_index(games, self._n)
        dt = self._config.dt
        return [
            {
                "los": bool(self._los[g]),
                "time": int(self._steps[g]) * dt,
                "outcome": OUTCOMES[int(self._outcome[g])],
                "pursuer_position": (
                    float(self._positions[g, 0, 0]),
                    float(self._positions[g, 0, 1]),
                ),
                "evader_position": (
                    float(self._positions[g, 1, 0]),
                    float(self._positions[g, 1, 1]),
                ),
            }
            for g in index
        ]

    # ----------------------------------------------------------------------------------------

    def _group(
        self, index: np.ndarray, configs: list[GameConfig]
    ) -> tuple[dict[GameConfig, list[int]], dict[GameConfig, _Geometry]]:
        """The reset games' positions in `index` by config (in the order the configs first
        appear), and each config's geometry: the engine's, a kept game's row, or a new one."""
        groups: dict[GameConfig, list[int]] = {}
        geometries: dict[GameConfig, _Geometry] = {}
        for k, config in enumerate(configs):
            groups.setdefault(config, []).append(k)
            if config in geometries:
                continue
            g = int(index[k])
            if config == self._config:
                geometries[config] = self._geometry
            elif config == self._configs[g]:  # a game that keeps its own game: its row has it
                geometries[config] = self._table.geometry(int(self._rows[g]), self._geometry.rules)
            else:
                geometries[config] = _geometry(config)
        return groups, geometries

    def _adopt(self, games: np.ndarray, config: GameConfig, geometry: _Geometry) -> None:
        """`games` play `config`'s game (of `geometry`) from now on."""
        if config == self._config:
            self._rows[games] = 0
        else:  # each game its own row, 1 + its index (already there where it kept its game)
            self._table.grow(self._n + 1)
            for g in games.tolist():
                if self._rows[g] != 1 + g or self._configs[g] != config:
                    self._table.store(1 + g, geometry, config)
            self._rows[games] = 1 + games
        for g in games.tolist():
            self._configs[g] = config

    def _given(
        self,
        agent: str,
        value: ArrayLike | None,
        index: np.ndarray,
        configs: Sequence[GameConfig],
    ) -> np.ndarray | None:
        """Given start positions, (k, 2) float64, checked as the env checks its reset options
        (row k in the game of configs[k])."""
        if value is None:
            return None
        try:
            xy = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{agent} starts must be numbers, got {value!r}") from None
        if xy.shape != (len(index), 2):
            raise ValueError(
                f"{agent} starts must have shape ({len(index)}, 2), one row per reset game, "
                f"got shape {xy.shape}"
            )
        if not np.isfinite(xy).all():
            k = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
            raise ValueError(f"game {int(index[k])}: {agent} start {xy[k].tolist()} must be finite")
        for k, (x, y) in enumerate(xy.tolist()):
            problem = start_problem(x, y, configs[k])
            if problem is not None:
                raise ValueError(f"game {int(index[k])}: {agent} start ({x}, {y}) {problem}")
        return xy

    def _sees(self, pursuer: np.ndarray, evader: np.ndarray, geometry: _Geometry) -> np.ndarray:
        """Whether each pursuer sees its evader in the game of `geometry`."""
        return _sees_all(
            geometry.blocker,
            np.array([geometry.blocker.shape[1]], dtype=np.int64),
            geometry.rules,
            np.ascontiguousarray(pursuer),
            np.ascontiguousarray(evader),
        )

    def _draw_starts(
        self,
        k: int,
        pursuer: np.ndarray | None,
        evader: np.ndarray | None,
        config: GameConfig,
        geometry: _Geometry,
    ) -> np.ndarray:
        """(k, 2, 2) starts in `config`'s game (of `geometry`): the given ones, the rest drawn as
        the env draws them (a pursuer outside S*, an evader anywhere in free space, redrawn
        until they see each other)."""
        starts = np.empty((k, 2, 2))
        if pursuer is not None:
            starts[:, 0] = pursuer
        if evader is not None:
            starts[:, 1] = evader
        if pursuer is not None and evader is not None:
            return starts
        half = config.arena_half_width
        missing = np.arange(k)
        for _ in range(0, MAX_START_DRAWS, START_CANDIDATES):
            if not missing.size:
                return starts
            # START_CANDIDATES candidate pairs per game still without a start: the given
            # position where there is one, draws elsewhere. draw_positions drops the candidates
            # in the obstacle (or S*), so the slots it leaves short are no candidates.
            candidates = np.repeat(starts[missing], START_CANDIDATES, axis=0)
            usable = np.ones(len(candidates), dtype=bool)
            for agent, given, distance, outside_star in (
                (0, pursuer, config.pursuer_distance, True),
                (1, evader, config.evader_distance, False),
            ):
                if given is None:
                    drawn = draw_positions(
                        self._rng, config.corner_angle, distance, len(candidates), outside_star
                    )
                    candidates[: len(drawn), agent] = drawn
                    usable[len(drawn) :] = False
            accepted = usable.copy()
            accepted[usable] = self._sees(candidates[usable, 0], candidates[usable, 1], geometry)
            # The env also refuses drawn starts within CONTACT_GAP of a wall (`start_problem`);
            # only candidates that close to the arena's edge can break that rule.
            near_wall = accepted & (np.abs(candidates).max(axis=(1, 2)) > half - 1e-6)
            for candidate in np.flatnonzero(near_wall):
                for x, y in candidates[candidate].tolist():
                    accepted[candidate] &= start_problem(x, y, config) is None
            # Each game takes the first of its candidates that passed.
            per_game = accepted.reshape(len(missing), START_CANDIDATES)
            found = per_game.any(axis=1)
            first = np.argmax(per_game, axis=1)
            chosen = candidates.reshape(len(missing), START_CANDIDATES, 2, 2)[
                np.flatnonzero(found), first[found]
            ]
            starts[missing[found]] = chosen
            missing = missing[~found]
        if not missing.size:
            return starts
        raise ValueError(
            f"no random start found in {MAX_START_DRAWS} draws of pursuer_distance = "
            f"{config.pursuer_distance} and evader_distance = {config.evader_distance}: no pair "
            "saw each other; widen them or give starts to reset"
        )


def game_index(games: ArrayLike | None, n_games: int) -> np.ndarray:
    """`games` (indices or a boolean mask of `n_games`; all if None) as game indices, checked:
    ValueError for a mask of another shape, indices out of range or repeated."""
    if games is None:
        return np.arange(n_games)
    index = np.asarray(games)
    if index.dtype == bool:
        if index.shape != (n_games,):
            raise ValueError(
                f"games as a mask must have shape ({n_games},), got shape {index.shape}"
            )
        return np.flatnonzero(index)
    if index.ndim != 1 or (index.size and not np.issubdtype(index.dtype, np.integer)):
        raise ValueError(f"games must be game indices or a boolean mask, got {games!r}")
    index = index.astype(np.int64)
    if index.size and (index.min() < 0 or index.max() >= n_games):
        raise ValueError(f"games must be indices in [0, {n_games - 1}], got {games!r}")
    if np.unique(index).size != index.size:
        raise ValueError(f"games must not repeat a game, got {games!r}")
    return index


def checked_configs(
    configs: Sequence[GameConfig] | None,
    index: np.ndarray,
    base: GameConfig,
    current: Sequence[GameConfig],
) -> list[GameConfig]:
    """The GameConfig of each reset game `index`: its `current` one, or the one `configs` gives
    it, checked (a GameConfig, differing from the batch's `base` only in PER_GAME_FIELDS) and
    made a plain one; ValueError naming the game."""
    if configs is None:
        return [current[g] for g in index.tolist()]
    if isinstance(configs, GameConfig) or not isinstance(configs, Sequence):
        raise ValueError(
            f"configs must be a sequence of GameConfig, one per reset game, got {configs!r}"
        )
    if len(configs) != len(index):
        raise ValueError(
            f"configs must have one GameConfig per reset game ({len(index)}), got {len(configs)}"
        )
    shared = {f.name: getattr(base, f.name) for f in fields(GameConfig)}
    checked = []
    for k, config in enumerate(configs):
        if not isinstance(config, GameConfig):
            raise ValueError(
                f"game {int(index[k])}: configs[{k}] must be a GameConfig, got {config!r}"
            )
        values = {name: getattr(config, name) for name in shared}
        for name, value in values.items():
            if name not in PER_GAME_FIELDS and value != shared[name]:
                raise ValueError(
                    f"game {int(index[k])}: configs may differ from the engine's config only "
                    f"in {', '.join(PER_GAME_FIELDS)}; its {name} is {value!r}, the engine's "
                    f"{shared[name]!r}"
                )
        checked.append(GameConfig(**values))
    return checked


def _commands(agent: str, actions: ArrayLike, n_games: int) -> np.ndarray:
    """`scale_command` of every game's action: (n_games, 2) float64 in the unit disc.

    The actions must be a real (integer or float) array of shape (n_games, 2), finite; else
    ValueError naming the agent and the first bad game.
    """
    # A masked array is refused before np.asarray drops its mask, as the env refuses one.
    command = None if isinstance(actions, np.ma.MaskedArray) else np.asarray(actions)
    if command is None or command.dtype.kind not in "iuf":
        raise ValueError(
            f"{agent} actions must be a real array of shape ({n_games}, 2), got {actions!r}"
        )
    if command.shape != (n_games, 2):
        raise ValueError(
            f"{agent} actions must have shape ({n_games}, 2), one row per game, got shape "
            f"{command.shape}"
        )
    command = command.astype(np.float64)  # a copy, scaled in place below
    if not np.isfinite(command).all():
        game = int(np.flatnonzero(~np.isfinite(command).all(axis=1))[0])
        raise ValueError(f"action for {agent!r} in game {game} must be finite, got {command[game]}")
    # scale_command, row by row: divide by the larger entry first, then by the length.
    largest = np.abs(command).max(axis=1)
    over = largest > 1.0
    if over.any():
        command[over] /= largest[over, None]
    # Python's math.hypot, not numpy's: they can differ in the last bit, and the env uses the
    # former. Only commands of length near 1 or more (entries within [-1, 1] here) can need it.
    x, y = command[:, 0], command[:, 1]
    near = np.flatnonzero(x * x + y * y > 1.0 - HYPOT_MARGIN)
    if near.size:
        length = _python_hypot(x[near], y[near]).astype(np.float64)
        over = length > 1.0
        command[near[over]] /= length[over, None]
    return command


def _check_seed(seed: object) -> None:
    """ValueError unless `seed` is None or a non-negative whole number (numpy's seeds)."""
    if seed is None:
        return
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be None or a non-negative int, got {seed!r}")


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view
