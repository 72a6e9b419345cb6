"""The game's value in bulk: `game_values` against `plan_pursuit`, one game at a time.

`game_values` reduces and decides N games at once, each with its own evader; `plan_pursuit` plans
one game and builds its path. The tracking time, the winner and the terminal of every game must
be the same bit for bit: both run the same arithmetic on each game, elementwise, and the bulk
value only leaves out the paths.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from corner_env.geometry import in_obstacle
from policies import plan_pursuit
from policies.solver import _star_leg_feasible, reduce_games, star_legs
from policies.value import CHUNK, game_values, tracking_time

ARENA = 10.0  # half width of the default arena
# (corner angle, evader speed) with the pursuer at speed 1: narrow to wide corners, slow to fast
# evaders; between them every word and terminal of the planner occurs.
GAMES = [(0.4, 1.5), (0.6, 1.0), (math.pi / 2, 0.6), (2.0, 0.3), (2.6, 1.0)]


def free_positions(rng: np.random.Generator, n: int, alpha: float) -> np.ndarray:
    """n uniform random positions in the arena outside the obstacle."""
    out = np.empty((0, 2))
    while len(out) < n:
        q = rng.uniform(-ARENA, ARENA, (2 * n, 2))
        out = np.concatenate([out, q[~in_obstacle(q[:, 0], q[:, 1], alpha)]])
    return out[:n]


def near_bar(rng: np.random.Generator, n: int, alpha: float, ratio: float) -> tuple:
    """n games with the pursuer on or just ahead of the evader's initial bar, where the words that
    ride the bar (C-ST, ST-C-ST) occur; half of them mirrored above the corner."""
    pursuers, evaders = [], []
    for _ in range(n):
        fe = rng.uniform(max(alpha, 0.05), math.pi - 0.05)
        re = rng.uniform(0.5, 4.0)
        ahead = 1e-9 if rng.random() < 0.3 else rng.uniform(0.0, 0.1)
        fp, rp = fe - math.pi + ahead, re / ratio * rng.uniform(0.3, 1.2)
        p, e = (rp * math.cos(fp), rp * math.sin(fp)), (re * math.cos(fe), re * math.sin(fe))
        if rng.random() < 0.5:  # above the corner: reflected across the bisector of S*
            c, s = math.cos(alpha), math.sin(alpha)
            p = (c * p[0] + s * p[1], s * p[0] - c * p[1])
            e = (c * e[0] + s * e[1], s * e[0] - c * e[1])
        pursuers.append(p)
        evaders.append(e)
    return np.array(pursuers), np.array(evaders)


def mixed_games(seed: int, alpha: float, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Random games in the arena, games near the bar, and the degenerate starts, shuffled into
    one batch so that neighbouring games differ in every respect."""
    rng = np.random.default_rng(seed)
    arena = free_positions(rng, 50, alpha), free_positions(rng, 50, alpha)
    bar = near_bar(rng, 40, alpha, ratio)
    p_free, e_free = free_positions(rng, 2, alpha), free_positions(rng, 2, alpha)
    # Just below S*, within CORNER_RADIUS of the corner: counts as in S*.
    by_corner = 5e-10 * np.array([math.cos(-0.3), math.sin(-0.3)])
    degenerate = (
        np.concatenate([p_free, [[0.0, 0.0], by_corner]]),
        np.concatenate([[[0.0, 0.0], [0.0, 0.0]], e_free]),  # evader at the corner, twice
    )
    pursuers = np.concatenate([arena[0], bar[0], degenerate[0]])
    evaders = np.concatenate([arena[1], bar[1], degenerate[1]])
    order = rng.permutation(len(pursuers))
    return pursuers[order], evaders[order]


def test_bulk_value_is_plan_pursuits_game_by_game() -> None:
    """Bit for bit, in batches that reach every word and terminal (the plans say which)."""
    words, terminals = set(), set()
    for alpha, ratio in GAMES:
        pursuers, evaders = mixed_games(int(alpha * 1000 + ratio * 10), alpha, ratio)
        game = {"corner_angle": alpha, "pursuer_speed": 1.0, "evader_speed": ratio}
        value = game_values(pursuers, evaders, **game)
        assert value.tracking_time.shape == value.pursuer_wins.shape == (len(pursuers),)
        for i, (p, e) in enumerate(zip(pursuers, evaders, strict=True)):
            plan = plan_pursuit(p, e, **game)
            assert value.tracking_time[i] == plan.tracking_time, (alpha, ratio, p, e)
            assert value.pursuer_wins[i] == plan.pursuer_wins, (alpha, ratio, p, e)
            assert value.terminal[i] == plan.terminal, (alpha, ratio, p, e)
            at_corner = math.hypot(*e) == 0.0
            words.add("evader at the corner" if at_corner and plan.word == "" else plan.word)
            terminals.add(plan.terminal)
    assert {"ST", "C-ST", "ST-C-ST", "S*", "evader at the corner"} <= words
    assert terminals == {"bar", "corner", "star", "hidden"}


def test_every_chunk_gets_its_own_games() -> None:
    """Games past the first CHUNK are decided with their own evaders too."""
    rng = np.random.default_rng(7)
    alpha, n = 0.6, CHUNK + 60
    pursuers, evaders = free_positions(rng, n, alpha), free_positions(rng, n, alpha)
    value = game_values(pursuers, evaders, corner_angle=alpha, evader_speed=1.0)
    for i in range(CHUNK - 30, n):
        plan = plan_pursuit(pursuers[i], evaders[i], corner_angle=alpha, evader_speed=1.0)
        assert value.tracking_time[i] == plan.tracking_time
        assert value.terminal[i] == plan.terminal


def test_trying_the_nearest_target_first_changes_no_verdict() -> None:
    """`_star_leg_feasible` tries the other targets only where the nearest fails: the same
    verdicts as checking every leg of every start at once, on starts that the nearest target
    wins and on starts that only later ones win (the checks below make sure there are both)."""
    rng = np.random.default_rng(11)
    alpha, speed = 0.6, 1.0
    p, e = free_positions(rng, 4096, alpha), free_positions(rng, 4096, alpha)
    red = reduce_games(p[:, 0], p[:, 1], e[:, 0], e[:, 1], alpha, 1.0, speed)
    active = ~red.in_star & ~red.hidden
    rho0, psi0, goal = red.rho0[active], red.psi0[active], red.goal[active]
    starts = (rho0 * np.cos(psi0), rho0 * np.sin(psi0), psi0, np.zeros(rho0.size), goal)
    every = star_legs(*starts)[0]
    assert (every[:, 0]).sum() >= 100
    assert (~every[:, 0] & every[:, 1:].any(axis=1)).sum() >= 5  # won by later targets only
    np.testing.assert_array_equal(_star_leg_feasible(*starts), every.any(axis=1))


def test_one_evader_for_all_is_tracking_time() -> None:
    rng = np.random.default_rng(3)
    pursuers = free_positions(rng, 200, 1.2).reshape(10, 20, 2)
    evader = (-1.5, 2.0)
    one = tracking_time(pursuers, evader, corner_angle=1.2)
    bulk = game_values(pursuers.reshape(-1, 2), np.tile(evader, (200, 1)), corner_angle=1.2)
    assert one.tracking_time.shape == (10, 20)
    np.testing.assert_array_equal(one.tracking_time.ravel(), bulk.tracking_time)
    np.testing.assert_array_equal(one.terminal.ravel(), bulk.terminal)


def test_no_games_give_empty_values() -> None:
    value = game_values(np.zeros((0, 2)), np.zeros((0, 2)))
    assert value.tracking_time.shape == value.pursuer_wins.shape == value.terminal.shape == (0,)


GOOD_P = np.array([[3.0, -1.0], [2.0, -2.0], [4.0, 0.5]])
GOOD_E = np.array([[-2.0, 2.0], [-1.0, 1.0], [-3.0, 0.5]])


def _with(array: np.ndarray, i: int, row: tuple[float, float]) -> np.ndarray:
    out = array.copy()
    out[i] = row
    return out


@pytest.mark.parametrize(
    ("pursuers", "evaders", "error", "match"),
    [
        (GOOD_P[:, :1], GOOD_E, ValueError, r"pursuers must have shape \(N, 2\), got \(3, 1\)"),
        (GOOD_P, GOOD_E.ravel(), ValueError, r"evaders must have shape \(N, 2\), got \(6,\)"),
        (GOOD_P, GOOD_E[:2], ValueError, r"both have shape \(N, 2\), got \(3, 2\) and \(2, 2\)"),
        (GOOD_P[None], GOOD_E[None], ValueError, r"both have shape \(N, 2\)"),
        (GOOD_P[0], GOOD_E[0], ValueError, r"both have shape \(N, 2\), got \(2,\) and \(2,\)"),
        (3.0, GOOD_E, ValueError, r"pursuers must have shape \(N, 2\), got \(\)"),
        ([[1.0, -2.0], [3.0]], GOOD_E[:2], ValueError, r"pursuers must have shape \(N, 2\): "),
        (GOOD_P, [[-1.0, 2.0, 3.0], [1.0, 1.0]], ValueError, r"evaders must have shape \(N, 2\): "),
        (GOOD_P, [[-1.0, None]] * 3, TypeError, r"evaders must be real numbers.*object"),
        (
            _with(GOOD_P, 2, (math.nan, 1.0)),
            GOOD_E,
            ValueError,
            r"pursuers position of game 2 must be finite, got \(nan, 1\)",
        ),
        (
            GOOD_P,
            _with(GOOD_E, 1, (1.0, math.inf)),
            ValueError,
            r"evaders position of game 1 must be finite",
        ),
        (
            _with(GOOD_P, 1, (-1.0, -1.0)),
            GOOD_E,
            ValueError,
            r"pursuers position of game 1 is inside the obstacle",
        ),
        (
            GOOD_P,
            _with(GOOD_E, 2, (-0.5, -3.0)),
            ValueError,
            r"evaders position of game 2 is inside the obstacle",
        ),
        (GOOD_P > 0, GOOD_E, TypeError, r"pursuers must be real numbers.*bool"),
        (GOOD_P, GOOD_E.astype(str), TypeError, r"evaders must be real numbers"),
        (GOOD_P, GOOD_E.astype(complex), TypeError, r"evaders must be real numbers"),
    ],
)
def test_bad_positions_are_refused(pursuers, evaders, error, match) -> None:
    with pytest.raises(error, match=match):
        game_values(pursuers, evaders)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"corner_angle": 0.0}, "corner_angle"),
        ({"corner_angle": math.pi}, "corner_angle"),
        ({"pursuer_speed": 0.0}, "pursuer_speed"),
        ({"evader_speed": math.nan}, "evader_speed"),
    ],
)
def test_bad_parameters_are_refused(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        game_values(GOOD_P, GOOD_E, **kwargs)


def test_a_call_changes_nothing_rejected_or_not() -> None:
    """Neither a refused call nor a good one writes into its inputs or changes a later value."""
    before = game_values(GOOD_P, GOOD_E, evader_speed=0.9)
    pursuers = _with(GOOD_P, 2, (-1.0, -2.0))  # game 2 inside the obstacle
    evaders = GOOD_E.copy()
    with pytest.raises(ValueError, match="game 2"):
        game_values(pursuers, evaders, evader_speed=0.9)
    np.testing.assert_array_equal(pursuers, _with(GOOD_P, 2, (-1.0, -2.0)))
    np.testing.assert_array_equal(evaders, GOOD_E)
    frozen_p, frozen_e = GOOD_P.copy(), GOOD_E.copy()
    frozen_p.flags.writeable = frozen_e.flags.writeable = False  # a write would raise
    after = game_values(frozen_p, frozen_e, evader_speed=0.9)
    np.testing.assert_array_equal(after.tracking_time, before.tracking_time)
    np.testing.assert_array_equal(after.terminal, before.terminal)
