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
from corner_env.rules import OBSERVATION_SIZE
from corner_env.vector_sb3 import RoleVecEnv
from policies import DominantPursuer, PlanAwareEvader, RandomEvader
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
