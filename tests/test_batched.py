"""The batched engine against the pymunk env, game by game and step by step.

Every scenario plays N games in `BatchedGame` and N pymunk envs from the same starts with the same
actions, and compares after every step: positions (bit for bit; the engine repeats pymunk's
arithmetic), observations, rewards, terminations, truncations and outcomes. Games that end are
restarted in both from the engine's next drawn start; with per-game configs, each game also gets
a newly drawn game (corner angle, speeds) at every restart, and its pymunk env is built for it.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import asdict, replace

import numpy as np
import pytest
from scipy import stats

from corner_env import GameConfig, parallel_env, rules
from corner_env.batched import MAX_GAMES, BatchedGame, _commands
from corner_env.config import CONTACT_GAP
from corner_env.corner_tracking import scale_command
from corner_env.rules import OUTCOMES
from corner_env.world import sees, sight_blocker

# Far beyond any rounding: a step that breaks the twins fails here with its place named, and one
# that differs in the last bit fails the tests' count of exact steps. Positions agree bit for bit,
# casts straight into an arena corner included (both engines stop on the wall pymunk's
# bounding-box tree visits first along the cast).
POSITION_TOLERANCE = 1e-9

Policy = Callable[[BatchedGame, np.random.Generator], tuple[np.ndarray, np.ndarray]]


def play_side_by_side(
    config: GameConfig,
    policy: Policy,
    n_games: int,
    n_steps: int,
    seed: int,
    draw_game: Callable[[np.random.Generator], GameConfig] | None = None,
) -> dict[str, int]:
    """Play both engines; assert agreement after every step; count what happened. With
    `draw_game`, every (re)started game plays a game drawn by it."""
    games = BatchedGame(n_games, config, seed=seed)
    draws = np.random.default_rng(seed + 1000)
    if draw_game is None:
        games.reset()
    else:
        games.reset(configs=[draw_game(draws) for _ in range(n_games)])
    envs = [parallel_env(**asdict(game_config)) for game_config in games.configs]

    def restart(game: int) -> None:
        if draw_game is not None:
            envs[game] = parallel_env(**asdict(games.configs[game]))
        envs[game].reset(
            options={
                "pursuer": tuple(games.pursuer[game].tolist()),
                "evader": tuple(games.evader[game].tolist()),
            }
        )

    for game in range(n_games):
        restart(game)
    rng = np.random.default_rng(seed)
    counts = dict.fromkeys([*OUTCOMES[1:], "exact"], 0)
    for _ in range(n_steps):
        ended = np.flatnonzero(~games.running)
        if ended.size:
            if draw_game is None:
                games.reset(ended)
            else:
                games.reset(ended, configs=[draw_game(draws) for _ in ended])
            for game in ended:
                restart(int(game))
        pursuer_actions, evader_actions = policy(games, rng)
        result = games.step(pursuer_actions, evader_actions)
        for game, env in enumerate(envs):
            actions = {"pursuer": pursuer_actions[game], "evader": evader_actions[game]}
            observations, rewards, terminations, truncations, infos = env.step(actions)
            info = infos["pursuer"]
            assert env.config == games.configs[game]
            where = f"game {game} at step {info['time'] / config.dt:.0f}"
            ours = np.array([games.pursuer[game], games.evader[game]])
            theirs = np.array([info["pursuer_position"], info["evader_position"]])
            assert np.abs(ours - theirs).max() <= POSITION_TOLERANCE, where
            counts["exact"] += int(np.array_equal(ours, theirs))
            assert np.abs(observations["pursuer"] - result.observations[game]).max() <= 1e-6
            assert observations["pursuer"][8:].tolist() == result.observations[game, 8:].tolist()
            assert rewards["pursuer"] == result.rewards[game], where
            assert terminations["pursuer"] == result.terminated[game], where
            assert truncations["pursuer"] == result.truncated[game], where
            assert info["outcome"] == OUTCOMES[games.outcome[game]], where
            assert games.infos([game])[0].keys() == info.keys(), where
            if info["outcome"] is not None:
                counts[info["outcome"]] += 1
    return counts


def uniform_actions(games: BatchedGame, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random commands up to twice the unit box: many longer than 1, so scaled back."""
    n = games.n_games
    return rng.uniform(-2.0, 2.0, (n, 2)), rng.uniform(-2.0, 2.0, (n, 2)).astype(np.float32)


def toward(points: np.ndarray, targets: np.ndarray, gain: float = 5.0) -> np.ndarray:
    """Commands from points to targets, usually much longer than 1 (scaled back by the game)."""
    return gain * (targets - points)


def into_the_tip(games: BatchedGame, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Both agents aim at the corner, or a hair beside it: onto the tip, then along the edges."""
    n = games.n_games
    jitter = rng.choice([0.0, 1e-12, -1e-12, 1e-9, 1e-7], (n, 2))
    return toward(games.pursuer, jitter), toward(games.evader, jitter)


def along_the_edges(games: BatchedGame, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Agents run along an edge's direction (of each game's own corner) with a tiny component
    into the obstacle (down to below Munk2D's parallel-face guard), or straight at the edge."""
    n = games.n_games
    alpha = [c.corner_angle for c in games.configs]
    e2 = np.array([[math.cos(math.pi + a), math.sin(math.pi + a)] for a in alpha])
    edges = np.stack([np.tile([-1.0, 0.0], (n, 1)), e2], axis=1)  # (n, edge, 2)
    inward = np.stack([np.tile([0.0, -1.0], (n, 1)), np.stack([-e2[:, 1], e2[:, 0]], 1)], 1)
    which = rng.integers(0, 2, (2, n))
    tilt = rng.choice([0.0, 1e-8, 1e-4, 1e-2, 0.3, 10.0], (2, n, 1))
    sign = rng.choice([-1.0, 1.0], (2, n, 1))
    game = np.arange(n)
    commands = sign * edges[game, which] + tilt * inward[game, which]
    return commands[0], commands[1]


def into_the_walls(games: BatchedGame, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Aim at the arena's corners, exactly diagonal, and at points just beyond the walls."""
    half = games.config.arena_half_width
    n = games.n_games
    corners = half * rng.choice([-1.0, 1.0], (2, n, 2))
    beyond = rng.uniform(-1.5 * half, 1.5 * half, (2, n, 2))
    targets = np.where(rng.random((2, n, 1)) < 0.5, corners, beyond)
    return toward(games.pursuer, targets[0], 100.0), toward(games.evader, targets[1], 100.0)


CONFIGS = {
    "default": GameConfig(max_cycles=150),
    "narrow": GameConfig(corner_angle=0.3, evader_speed=0.9, max_cycles=150),
    "wide": GameConfig(corner_angle=2.8, pursuer_speed=2.0, evader_speed=1.5, dt=0.2),
    "no_star_end": GameConfig(corner_angle=1.2, terminate_in_star=False, max_cycles=120),
    # A sensing range of 3: games end by range as well as behind the corner.
    "short_sight": GameConfig(corner_angle=1.2, sensing_range=3.0, max_cycles=150),
    # Moves of 7.5 and 6 units a step: casts that cross the arena and slide along three surfaces.
    "long_moves": GameConfig(
        corner_angle=2.0, pursuer_speed=15.0, evader_speed=12.0, dt=0.5, terminate_in_star=False
    ),
}
POLICIES = {
    "uniform": uniform_actions,
    "tip": into_the_tip,
    "edges": along_the_edges,
    "walls": into_the_walls,
}


@pytest.mark.parametrize("config_name", sorted(CONFIGS))
@pytest.mark.parametrize("policy_name", sorted(POLICIES))
def test_every_step_matches_the_pymunk_env(config_name: str, policy_name: str) -> None:
    config = CONFIGS[config_name]
    seed = sorted(CONFIGS).index(config_name) * 10 + sorted(POLICIES).index(policy_name)
    counts = play_side_by_side(config, POLICIES[policy_name], n_games=24, n_steps=120, seed=seed)
    assert counts["exact"] == 24 * 120  # every step bit for bit
    assert sum(counts[outcome] for outcome in OUTCOMES[1:]) > 0  # games ended, were restarted


@pytest.mark.parametrize("corner", [(1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)])
def test_a_run_into_an_arena_corner_and_back_past_the_tip_is_the_envs(
    corner: tuple[float, float],
) -> None:
    """The evader runs at full speed straight into an arena corner: its cast hits two walls at
    the same point, and pymunk stops it off the wall its bounding-box tree meets first along the
    cast; off the other, the stop differs in the last bit. Its next move, back along the
    diagonal through the obstacle's tip (14.47 units a step), passes the tip from one stop and
    slides off it from the other (0.1 to 0.28 units apart): the engine must stop where pymunk
    does. From (10, -10) the evader passes the tip."""
    config = GameConfig(corner_angle=2.0, pursuer_speed=15.0, evader_speed=28.94, dt=0.5)
    pursuer, evader = (5.0, -1.0), (3.0 * corner[0], 3.0 * corner[1])
    games = BatchedGame(1, config, seed=0)
    games.reset(pursuer=[pursuer], evader=[evader])
    env = parallel_env(**asdict(config))
    env.reset(options={"pursuer": pursuer, "evader": evader})
    standing = np.zeros(2)
    for move in (np.array(corner), -np.array(corner)):
        result = games.step(standing[None], move[None])
        _, rewards, terminations, _, infos = env.step({"pursuer": standing, "evader": move})
        assert games.evader[0].tolist() == list(infos["pursuer"]["evader_position"])
        assert rewards["pursuer"] == result.rewards[0]
        assert terminations["pursuer"] == result.terminated[0]
    if corner == (1.0, -1.0):
        assert np.abs(games.evader[0] - [-0.2318351247693, 0.2318351247693]).max() < 1e-12


def draw_game_of(base: GameConfig) -> Callable[[np.random.Generator], GameConfig]:
    """Games of `base` with a corner angle drawn wide (the `angles` suite's range and past) and
    speeds from half the base's to the base's (the speed ratio over the `speeds` suite's range
    and past), so moves no longer than the base's. (Longer ones, of 14.5 units a step with
    --evader-speed 29 and --dt 0.5, run into the arena's corners and back past the tip: see
    test_a_run_into_an_arena_corner_and_back_past_the_tip_is_the_envs.)"""

    def draw(rng: np.random.Generator) -> GameConfig:
        return replace(
            base,
            corner_angle=float(rng.uniform(0.2, 2.9)),
            pursuer_speed=float(base.pursuer_speed * rng.choice([1.0, rng.uniform(0.5, 1.0)])),
            evader_speed=float(base.evader_speed * rng.uniform(0.5, 1.0)),
        )

    return draw


@pytest.mark.parametrize("config_name", ["default", "long_moves"])
@pytest.mark.parametrize("policy_name", sorted(POLICIES))
def test_every_step_matches_the_pymunk_env_with_a_game_per_game(
    config_name: str, policy_name: str
) -> None:
    config = CONFIGS[config_name]
    seed = 100 + sorted(CONFIGS).index(config_name) * 10 + sorted(POLICIES).index(policy_name)
    counts = play_side_by_side(
        config, POLICIES[policy_name], n_games=16, n_steps=160, seed=seed,
        draw_game=draw_game_of(config),
    )  # fmt: skip
    assert counts["exact"] == 16 * 160
    assert sum(counts[outcome] for outcome in OUTCOMES[1:]) > 0


def test_a_game_per_game_draws_its_starts_in_its_game_and_keeps_it() -> None:
    """Starts of a wide and a narrow corner (KS against each game's env); resets without
    configs keep each game's own; a reset back to the engine's config plays it again."""
    wide, narrow = GameConfig(corner_angle=2.5), GameConfig(corner_angle=0.5, evader_speed=1.2)
    games = BatchedGame(2000, GameConfig(), seed=0)
    games.reset(configs=[wide, narrow] * 1000)
    assert games.configs[:4] == (wide, narrow, wide, narrow)
    for k, config in enumerate((wide, narrow)):
        env = parallel_env(**asdict(config))
        theirs = np.array([env.reset(seed=s)[1]["pursuer"]["evader_position"] for s in range(800)])
        ours = games.evader_start[k::2]
        for measure in (np.arctan2, lambda y, x: np.hypot(x, y)):
            assert stats.ks_2samp(measure(ours[:, 1], ours[:, 0]),
                                  measure(theirs[:, 1], theirs[:, 0])).pvalue > 1e-3  # fmt: skip
    games.reset(np.arange(0, 2000, 2))
    assert games.configs[:2] == (wide, narrow)
    games.reset([0], configs=[GameConfig()])
    assert games.configs[0] == GameConfig() and games._rows[0] == 0


def test_bad_configs_name_the_game_and_change_nothing() -> None:
    games = BatchedGame(3, GameConfig(), seed=0)
    games.reset()
    before, configs = games.observations(), games.configs
    state = games._rng.bit_generator.state
    only = r"game 1: configs may differ .* only in corner_angle, pursuer_speed, evader_speed"
    with pytest.raises(ValueError, match=only + r"; its dt is 0.1"):
        games.reset([0, 1], configs=[GameConfig(), GameConfig(dt=0.1)])
    with pytest.raises(ValueError, match=r"one GameConfig per reset game \(2\), got 1"):
        games.reset([0, 1], configs=[GameConfig()])
    with pytest.raises(ValueError, match=r"game 2: configs\[0\] must be a GameConfig"):
        games.reset([2], configs=[{"corner_angle": 1.0}])
    with pytest.raises(ValueError, match="a sequence of GameConfig"):
        games.reset([2], configs=GameConfig())
    with pytest.raises(ValueError, match=r"game 1: pursuer start \(1.0, -2.0\) is in the obstacle"):
        # Given starts are checked in the new game: a corner of 2.5 rad reaches polar -0.64.
        wide = GameConfig(corner_angle=2.5)
        games.reset([0, 1], pursuer=[[1, -2], [1, -2]], configs=[GameConfig(), wide])
    assert np.array_equal(games.observations(), before) and games.configs == configs
    assert games._rng.bit_generator.state == state


def test_the_scenarios_reach_the_surfaces() -> None:
    """The adversarial scenarios do put agents on the obstacle's edges and the walls (else the
    equivalence above would not test the sliding)."""
    config = CONFIGS["long_moves"]
    games = BatchedGame(32, config, seed=5)
    games.reset()
    rng = np.random.default_rng(5)
    half, alpha = config.arena_half_width, config.corner_angle
    on_wall = on_edge = 0
    for policy in (into_the_walls, along_the_edges, into_the_tip):
        for _ in range(20):
            games.reset(np.flatnonzero(~games.running))
            games.step(*policy(games, rng))
            xy = np.concatenate([games.pursuer, games.evader])
            on_wall += int((np.abs(xy).max(axis=1) > half - 2 * CONTACT_GAP).sum())
            e1 = np.abs(xy[:, 1])
            e2 = np.abs(math.sin(alpha) * xy[:, 0] - math.cos(alpha) * xy[:, 1])
            on_edge += int((np.minimum(e1, e2) < 2 * CONTACT_GAP).sum())
    assert on_wall > 20
    assert on_edge > 20


def test_commands_are_the_envs_scaled_commands_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    scale = rng.choice([1e-300, 1e-5, 0.5, 1.0, 1.0 + 1e-12, 3.0, 1e10, 1e300], (20000, 1))
    special = [[1e300, 1e300], [-1e308, 1e308], [0.0, -0.0], [1.0, 0.0], [0.6, 0.8], [3.0, 4.0]]
    commands = np.concatenate([rng.normal(size=(20000, 2)) * scale, special])
    expected = [scale_command(float(x), float(y)) for x, y in commands]
    assert _commands("pursuer", commands, len(commands)).tolist() == [list(e) for e in expected]


def test_same_seed_same_games_bit_for_bit() -> None:
    runs = []
    for _ in range(2):
        games = BatchedGame(16, GameConfig(), seed=3)
        observations = [games.reset()]
        rng = np.random.default_rng(1)
        for _ in range(60):
            games.reset(np.flatnonzero(~games.running))
            observations.append(games.step(*uniform_actions(games, rng)).observations)
        runs.append(np.stack(observations))
    assert np.array_equal(runs[0], runs[1])
    other = BatchedGame(16, GameConfig(), seed=4)
    assert not np.array_equal(other.reset(), runs[0][0])


def test_reset_of_some_games_leaves_the_others() -> None:
    games = BatchedGame(6, GameConfig(), seed=0)
    games.reset()
    games.step(np.ones((6, 2)), np.ones((6, 2)))
    before = games.observations()
    games.reset([1, 4])
    after = games.observations()
    untouched = [0, 2, 3, 5]
    assert np.array_equal(before[untouched], after[untouched])
    assert np.array_equal(games.steps, [1, 0, 1, 1, 0, 1])
    assert not np.array_equal(before[[1, 4], 4:8], after[[1, 4], 4:8])  # new starts drawn


def test_given_starts_and_reseeding() -> None:
    games = BatchedGame(3, GameConfig(), seed=0)
    games.reset(pursuer=[[3.0, -1.0], [1.0, 2.0], [4.0, -0.5]], evader=[[-2, 2], [2, 2], [-1, 1]])
    assert games.pursuer.tolist() == [[3.0, -1.0], [1.0, 2.0], [4.0, -0.5]]
    assert games.evader_start.tolist() == [[-2.0, 2.0], [2.0, 2.0], [-1.0, 1.0]]
    first = games.reset(seed=11)
    assert np.array_equal(first, BatchedGame(3, GameConfig()).reset(seed=11))


def test_start_distribution_is_the_envs() -> None:
    """Radius and polar angle of both agents' starts, against the env's own draws (KS tests)."""
    config = GameConfig(corner_angle=1.0)
    games = BatchedGame(3000, config, seed=0)
    games.reset()
    env = parallel_env(corner_angle=1.0)
    env_starts = []
    for seed in range(1500):
        _, infos = env.reset(seed=seed)
        env_starts.append(
            (infos["pursuer"]["pursuer_position"], infos["pursuer"]["evader_position"])
        )
    reference = np.array(env_starts)
    for agent, ours in ((0, games.pursuer_start), (1, games.evader_start)):
        theirs = reference[:, agent]
        for measure in (
            lambda xy: np.hypot(xy[:, 0], xy[:, 1]),
            lambda xy: np.arctan2(xy[:, 1], xy[:, 0]),
        ):
            assert stats.ks_2samp(measure(ours), measure(theirs)).pvalue > 1e-3


def test_bad_actions_name_the_game_and_agent_and_change_nothing() -> None:
    games = BatchedGame(5, GameConfig(), seed=0)
    games.reset()
    before = games.observations()
    good = np.zeros((5, 2))
    bad = good.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"'evader' in game 3 must be finite"):
        games.step(good, bad)
    with pytest.raises(ValueError, match=r"pursuer actions must have shape \(5, 2\)"):
        games.step(np.zeros((4, 2)), good)
    with pytest.raises(ValueError, match="real array"):
        games.step(good, np.full((5, 2), "a"))
    with pytest.raises(ValueError, match="real array"):
        games.step(np.zeros((5, 2), dtype=bool), good)
    assert np.array_equal(games.observations(), before)
    assert np.array_equal(games.steps, np.zeros(5))


def test_a_masked_array_of_actions_is_refused_as_the_env_refuses_it() -> None:
    """np.asarray drops a mask: the masked entries would be played as their hidden data."""
    games = BatchedGame(3, GameConfig(), seed=0)
    games.reset()
    before = games.observations()
    masked = np.ma.masked_array(np.ones((3, 2)), mask=[[True, False]] * 3)
    with pytest.raises(ValueError, match="pursuer actions must be a real array"):
        games.step(masked, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="evader actions must be a real array"):
        games.step(np.zeros((3, 2)), np.ma.masked_array(np.ones((3, 2))))  # even with no mask
    assert np.array_equal(games.observations(), before)
    env = parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action for 'pursuer'"):
        env.step({"pursuer": masked[0], "evader": np.zeros(2)})


@pytest.mark.parametrize("seed", [1.5, -1, True, "1", np.float64(2.0)])
def test_a_bad_seed_is_refused_by_name_and_changes_nothing(seed: object) -> None:
    games = BatchedGame(4, GameConfig(), seed=0)
    games.reset()
    before = games.observations()
    message = r"seed must be None or a non-negative int, got "
    with pytest.raises(ValueError, match=message):
        games.reset(seed=seed)
    assert np.array_equal(games.observations(), before)
    twin = BatchedGame(4, GameConfig(), seed=0)
    twin.reset()
    assert np.array_equal(games.reset(), twin.reset())  # the generator was left as it was
    with pytest.raises(ValueError, match=message):
        BatchedGame(4, GameConfig(), seed=seed)
    assert (
        BatchedGame(2, seed=np.int64(7)).reset().tolist() == BatchedGame(2, seed=7).reset().tolist()
    )


@pytest.mark.parametrize("n_games", [10**12, MAX_GAMES + 1, 0, -3, 2.0, True])
def test_n_games_beyond_its_range_is_refused_before_anything_is_allocated(n_games: object) -> None:
    with pytest.raises(ValueError, match=rf"n_games must be a whole number in \[1, {MAX_GAMES}\]"):
        BatchedGame(n_games)  # a MemoryError (or minutes of allocating) if it got that far


def long_moves(games: BatchedGame, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Commands of every direction and length about 1: moves of up to 1e9 units a step."""
    n = games.n_games
    return rng.normal(size=(n, 2)), rng.normal(size=(n, 2))


def test_moves_far_beyond_the_largest_arena_are_the_envs_bit_for_bit() -> None:
    """Moves thousands of arenas long (each cast cut at CAST_REACH), in the largest arena
    GameConfig allows: every position the env's, to the last bit."""
    rng = np.random.default_rng(2)
    for trial in range(4):
        config = GameConfig(
            arena_half_width=1e4,
            pursuer_speed=float(10 ** rng.uniform(4, 6)),
            evader_speed=float(10 ** rng.uniform(4, 6)),
            dt=float(rng.uniform(100.0, 1000.0)),
            corner_angle=float(rng.uniform(0.1, 3.0)),
            pursuer_distance=(1.0, 1e4),
            evader_distance=(1.0, 1e4),
            max_cycles=4,
        )
        counts = play_side_by_side(config, long_moves, n_games=64, n_steps=4, seed=trial)
        assert counts["exact"] == 64 * 4, config


def test_bad_starts_name_the_game_and_change_nothing() -> None:
    games = BatchedGame(3, GameConfig(), seed=0)
    games.reset()
    before = games.observations()
    with pytest.raises(
        ValueError, match=r"game 2: pursuer start \(-1.0, -1.0\) is in the obstacle"
    ):
        games.reset(pursuer=[[3, -1], [1, 2], [-1, -1]])
    with pytest.raises(ValueError, match=r"game 1: evader start .* on a wall or outside"):
        games.reset([0, 1], evader=[[-2, 2], [10.0, 0.0]])
    with pytest.raises(ValueError, match=r"game 0: pursuer .* do not see each other"):
        games.reset([0], pursuer=[[0.5, -3.0]], evader=[[-3.0, 0.5]])
    with pytest.raises(ValueError, match=r"one row per reset game"):
        games.reset([0, 1], pursuer=[[3, -1]])
    with pytest.raises(ValueError, match=r"indices in \[0, 2\]"):
        games.reset([3])
    assert np.array_equal(games.observations(), before)


def test_stepping_an_ended_game_asks_for_its_reset() -> None:
    games = BatchedGame(2, GameConfig(max_cycles=1), seed=0)
    with pytest.raises(ValueError, match="game 0 was never reset"):
        games.step(np.zeros((2, 2)), np.zeros((2, 2)))
    games.reset()
    result = games.step(np.zeros((2, 2)), np.zeros((2, 2)))
    assert result.truncated.all()
    with pytest.raises(ValueError, match="game 0 is over"):
        games.step(np.zeros((2, 2)), np.zeros((2, 2)))


def test_the_plain_python_kernel_gives_the_same_games() -> None:
    """Without numba the same kernel runs as Python: the same games, bit for bit."""
    script = (
        "import json\n"
        "import numpy as np\n"
        "from corner_env import GameConfig\n"
        "from corner_env.batched import BatchedGame\n"
        "games = BatchedGame(8, GameConfig(corner_angle=0.7), seed=2)\n"
        "games.reset()\n"
        "rng = np.random.default_rng(2)\n"
        "out = []\n"
        "for _ in range(40):\n"
        "    games.reset(np.flatnonzero(~games.running))\n"
        "    tip = rng.uniform(-1e-9, 1e-9, (8, 2))\n"
        "    r = games.step(rng.uniform(-2, 2, (8, 2)), 5 * (tip - games.evader))\n"
        "    out.append(r.observations.tobytes().hex())\n"
        "games.reset(configs=[GameConfig(corner_angle=a, evader_speed=0.9) for a in\n"
        "    rng.uniform(0.5, 2.5, 8)])\n"  # a game per game too
        "for _ in range(40):\n"
        "    games.reset(np.flatnonzero(~games.running))\n"
        "    r = games.step(rng.uniform(-2, 2, (8, 2)), rng.uniform(-2, 2, (8, 2)))\n"
        "    out.append(r.observations.tobytes().hex())\n"
        "print(json.dumps(out))\n"
    )
    results = []
    for disable in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disable}
        run = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        )
        results.append(json.loads(run.stdout))
    compiled, plain = results
    assert len(compiled) == 80
    assert compiled == plain


def test_a_reset_that_finds_no_start_changes_nothing() -> None:
    """Pursuer starts within 2e-9 of the corner of a wedge this wide, outside S*: none keeps
    CONTACT_GAP from the obstacle, so reset gives up; the games and the generator stay."""
    config = GameConfig(corner_angle=3.0, pursuer_distance=(1.5e-9, 2e-9))
    games = BatchedGame(2, config, seed=0)
    games.reset(pursuer=[[4.0, 1.0], [3.0, 2.0]], evader=[[-1.0, 4.0], [2.0, 2.0]])
    games.step(np.full((2, 2), 0.5), np.full((2, 2), -0.3))
    before = games.observations()
    state = games._rng.bit_generator.state
    for seed in (None, 5):
        with pytest.raises(ValueError, match="no random start found"):
            games.reset([1], seed=seed)
        assert np.array_equal(games.observations(), before)
        assert games._rng.bit_generator.state == state


def test_the_short_sight_games_end_by_range() -> None:
    """The "short_sight" games above, played by the engine alone: some end with the sight line
    clear of the obstacle (pymunk's verdict) and the agents beyond the range; every escape is
    that or a blocked sight line."""
    config = CONFIGS["short_sight"]
    blocker = sight_blocker(config)
    games = BatchedGame(32, config, seed=5)
    games.reset()
    rng = np.random.default_rng(5)
    by_range = 0
    for _ in range(150):
        games.reset(np.flatnonzero(~games.running))
        games.step(*uniform_actions(games, rng))
        for game in np.flatnonzero(games.outcome == rules.ESCAPED):
            pursuer = tuple(games.pursuer[game].tolist())
            evader = tuple(games.evader[game].tolist())
            far = math.dist(pursuer, evader) > config.sensing_range
            clear = sees(blocker, pursuer, evader)
            assert far or not clear
            by_range += far and clear
    assert by_range > 0
