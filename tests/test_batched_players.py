"""Batched players against their single-game twins: the same action in every game at every step.

Games are played in the batched engine (itself tested step for step against the pymunk env); in
each, a fresh single-game player is reset when the game starts and asked for its action from the
same observation as the batched player. The end-to-end test then plays the batched open-loop
pursuer in a vector env against SB3's DummyVecEnv of pymunk envs with the single player.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from corner_env import CornerRushEvader, GameConfig, SingleAgentEnv
from corner_env.batched import BatchedGame
from corner_env.rules import OBSERVATION_SIZE, OUTCOMES
from corner_env.vector_sb3 import RoleVecEnv
from policies import DominantPursuer, PlanAwareEvader, RandomEvader, plan_pursuit
from policies.batched_players import (
    BatchedCornerRushEvader,
    BatchedDominantPursuer,
    BatchedPlanAwareEvader,
    BatchedRandomEvader,
)

N_GAMES = 16

PLAYERS: dict[str, tuple[str, Callable[..., Any], Callable[..., Any]]] = {
    # name: (role, batched player from (config, n), single player of game g from (config, g))
    "dominant": ("pursuer", BatchedDominantPursuer, lambda c, g: DominantPursuer(c)),
    "plan_aware": ("evader", BatchedPlanAwareEvader, lambda c, g: PlanAwareEvader(c)),
    "corner_rush": ("evader", BatchedCornerRushEvader, lambda c, g: CornerRushEvader(c)),
    "random": (
        "evader",
        lambda c, n: BatchedRandomEvader(c, n, seeds=np.arange(n) % 5),
        lambda c, g: RandomEvader(c, seed=g % 5),
    ),
}
CONFIGS = [
    GameConfig(max_cycles=80),
    GameConfig(corner_angle=2.2, pursuer_speed=1.0, evader_speed=0.8, dt=0.1, max_cycles=60),
]


@pytest.mark.parametrize("config", CONFIGS, ids=["default", "wide"])
@pytest.mark.parametrize("name", sorted(PLAYERS))
def test_batched_player_acts_as_its_single_twin(name: str, config: GameConfig) -> None:
    role, make_batched, make_single = PLAYERS[name]
    games = BatchedGame(N_GAMES, config, seed=1)
    observations = games.reset()
    batched = make_batched(config, N_GAMES)
    batched.reset(np.arange(N_GAMES), observations)
    singles = [make_single(config, g) for g in range(N_GAMES)]
    rng = np.random.default_rng(2)
    starts = N_GAMES
    for _ in range(150):
        ended = np.flatnonzero(~games.running)
        if ended.size:
            observations = games.reset(ended)
            batched.reset(ended, observations)
            for game in ended:
                getattr(singles[game], "reset", lambda: None)()
            starts += ended.size
        actions = batched.act(observations)
        expected = np.array([singles[g].act(observations[g]) for g in range(N_GAMES)])
        assert actions.dtype == np.float32
        assert np.array_equal(actions, expected)
        # The other role: random commands, often at full speed, so that games end both ways.
        other = rng.uniform(-1.0, 1.0, (N_GAMES, 2)) * rng.choice([1.0, 3.0], (N_GAMES, 1))
        pursuer, evader = (actions, other) if role == "pursuer" else (other, actions)
        observations = games.step(pursuer, evader).observations
    assert starts > 2 * N_GAMES  # games ended and restarted, the players were reset


def test_batched_pursuer_plays_the_single_pursuers_episodes_in_the_pymunk_env() -> None:
    """RoleVecEnv with the batched open-loop pursuer against DummyVecEnv of SingleAgentEnvs with
    DominantPursuer, replaying the same starts: the same trajectories, rewards and ends."""
    config = GameConfig(corner_angle=1.7, max_cycles=60)
    n = 6
    venv = RoleVecEnv("evader", BatchedDominantPursuer(config, n), n_games=n, config=config, seed=4)
    games = venv.vector.game.games
    first = venv.reset()
    starts: list[list[tuple[tuple, tuple]]] = [[] for _ in range(n)]

    def record(index: np.ndarray) -> None:
        for g in index:
            starts[g].append(
                (tuple(games.pursuer_start[g].tolist()), tuple(games.evader_start[g].tolist()))
            )

    record(np.arange(n))
    rng = np.random.default_rng(5)
    history = []
    for _ in range(120):
        angle = rng.uniform(-math.pi, math.pi, n)
        actions = np.stack([np.cos(angle), np.sin(angle)], axis=1).astype(np.float32)
        history.append((actions, venv.step(actions)))
        record(np.flatnonzero(games.steps == 0))

    class Replay(SingleAgentEnv):
        def __init__(self, game: int) -> None:
            super().__init__("evader", DominantPursuer(config), config=config)
            self.starts = list(starts[game])

        def reset(self, **kwargs: Any) -> Any:
            pursuer, evader = self.starts.pop(0)
            return super().reset(options={"pursuer": pursuer, "evader": evader})

    reference = DummyVecEnv([lambda g=g: Replay(g) for g in range(n)])
    assert np.array_equal(reference.reset(), first)
    ended = 0
    for actions, (observations, rewards, dones, infos) in history:
        ref_observations, ref_rewards, ref_dones, ref_infos = reference.step(actions)
        assert np.array_equal(observations, ref_observations)
        assert np.array_equal(rewards, ref_rewards)
        assert np.array_equal(dones, ref_dones)
        for g in np.flatnonzero(dones):
            ended += 1
            assert infos[g]["outcome"] == ref_infos[g]["outcome"]
            assert infos[g]["pursuer_position"] == ref_infos[g]["pursuer_position"]
    assert ended >= n


def test_players_refuse_unstarted_games_and_bad_observations() -> None:
    player = BatchedDominantPursuer(GameConfig(), 2)
    with pytest.raises(ValueError, match="game 0 has not started"):
        player.act(np.zeros((2, OBSERVATION_SIZE), dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(N, 10\)"):
        BatchedCornerRushEvader(GameConfig(), 2).act(np.zeros((2, 9)))
    with pytest.raises(ValueError, match="one seed per game"):
        BatchedRandomEvader(GameConfig(), 3, seeds=[1, 2])


# --- the corner rush round the corner, in many games ------------------------------------------


def play_out(
    games: BatchedGame, pursuer: Any, evader: Any, observations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every game's first episode from the starts it has: (N,) outcomes and (N,) times. A game
    that ends is restarted from its start (the engine steps only running games) and ignored."""
    pursuer_starts, evader_starts = games.pursuer_start.copy(), games.evader_start.copy()
    every = np.arange(games.n_games)
    pursuer.reset(every, observations)
    evader.reset(every, observations)
    outcomes = np.full(games.n_games, None, dtype=object)
    steps = np.zeros(games.n_games, dtype=np.int64)
    while any(outcome is None for outcome in outcomes):
        observations = games.step(pursuer.act(observations), evader.act(observations)).observations
        ended = np.flatnonzero(~games.running)
        first = [g for g in ended if outcomes[g] is None]
        outcomes[first] = [OUTCOMES[code] for code in games.outcome[first]]
        steps[first] = games.steps[first]
        if ended.size:
            observations = games.reset(
                ended, pursuer=pursuer_starts[ended], evader=evader_starts[ended]
            )
            pursuer.reset(ended, observations)
            evader.reset(ended, observations)
    return outcomes, steps * games.config.dt


def tracking_times(games: BatchedGame) -> np.ndarray:
    c = games.config
    return np.array(
        [
            plan_pursuit(
                tuple(p),
                tuple(e),
                corner_angle=c.corner_angle,
                pursuer_speed=c.pursuer_speed,
                evader_speed=c.evader_speed,
            ).tracking_time
            for p, e in zip(games.pursuer_start, games.evader_start, strict=True)
        ]
    )


CORNER_EVADERS = {"plan_aware": BatchedPlanAwareEvader, "corner_rush": BatchedCornerRushEvader}
# A start the corner-rushing evaders win at the corner (t_f* about 2.1 s) whose run ends just
# short of the corner, beside the edge the pursuer sees (tests/test_players.py plays it in the
# pymunk env).
SHORT_OF_THE_CORNER = (
    (4.091435620167602, -3.200884369852606),
    (0.058453353596715704, -1.2587072482859223),
)


@pytest.mark.parametrize("name", sorted(CORNER_EVADERS))
def test_batched_corner_rushing_evaders_round_the_corner_from_a_run_that_ends_just_short(
    name: str,
) -> None:
    config = GameConfig()
    games = BatchedGame(1, config)
    observations = games.reset(pursuer=[SHORT_OF_THE_CORNER[0]], evader=[SHORT_OF_THE_CORNER[1]])
    evader = CORNER_EVADERS[name](config, 1)
    outcomes, times = play_out(games, BatchedDominantPursuer(config, 1), evader, observations)
    tf = tracking_times(games)[0]
    assert outcomes[0] == "escaped"
    assert tf - 1e-4 <= times[0] <= tf + 2 * config.dt


def starts_near_the_edges(rng: np.random.Generator, corner_angle: float, n: int) -> np.ndarray:
    """n evader starts within 0.3 of edge E1 or E2 (drawn evenly), on its free side, up to 3 from
    the corner along it."""
    edge = np.where(rng.random(n) < 0.5, math.pi, math.pi + corner_angle)
    along, off = rng.uniform(0.0, 3.0, n), rng.uniform(1e-6, 0.3, n)
    normal = np.where(edge == math.pi, math.pi / 2.0, edge + math.pi / 2.0)
    return np.stack(
        [
            along * np.cos(edge) + off * np.cos(normal),
            along * np.sin(edge) + off * np.sin(normal),
        ],
        axis=1,
    )


@pytest.mark.parametrize("corner_angle", [math.pi / 2, 1.0, 2.5])
def test_corner_rushing_evaders_never_stall_where_the_value_says_they_win(
    corner_angle: float,
) -> None:
    """Evaders started near the obstacle's edges, pursuers drawn as the env draws them: wherever
    t_f* is finite and at least a second short of the horizon, the plan-aware and corner-rushing
    evaders end the game before the horizon against the open-loop pursuer (none is left on an
    edge or at the corner until the timeout); the plan-aware one within a few steps of t_f*."""
    config = GameConfig(corner_angle=corner_angle)
    n = 200
    evaders = starts_near_the_edges(np.random.default_rng(7), corner_angle, n)
    for name, make in CORNER_EVADERS.items():
        games = BatchedGame(n, config, seed=3)
        observations = games.reset(evader=evaders)
        outcomes, times = play_out(
            games, BatchedDominantPursuer(config, n), make(config, n), observations
        )
        tf = tracking_times(games)
        wins = np.isfinite(tf) & (tf < config.horizon - 1.0)
        assert wins.sum() > n // 10  # the scan holds starts the evader wins
        assert not (wins & (outcomes == "timeout")).any(), name
        if name == "plan_aware":
            escaped = wins & (outcomes == "escaped")
            assert escaped.sum() >= 0.95 * wins.sum()
            assert (times[escaped] <= tf[escaped] + 3 * config.dt).all()
