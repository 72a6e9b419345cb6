"""`RoleVecEnv`: a batch of games (the batched engine, or a pymunk env per game) as a
stable-baselines3 `VecEnv`, for one role; the training scripts' layers over it are in
`training.layers.vec_envs`.

A module of its own because it needs stable-baselines3 (the `train` extra), which
`corner_env.vector` does without: this module builds on that one, never the reverse.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from corner_env.batched import BatchedGame
from corner_env.config import GameConfig
from corner_env.pymunk_games import GameBatch
from corner_env.rules import Role
from corner_env.starts import BatchedStartSampler
from corner_env.vector import BatchedPlayer, RoleVectorEnv


class RoleVecEnv(VecEnv):
    """N games for one learning `role` against a batched `opponent`, as SB3 expects a VecEnv.

    `PPO("MlpPolicy", RoleVecEnv(...))` trains on it directly. As SB3's own `DummyVecEnv`: a game
    that ends is reset at once, its last observation is in `infos[i]["terminal_observation"]` and
    `infos[i]["TimeLimit.truncated"]` says whether the horizon ended it; such an info also holds
    the env's last "los", "time", "outcome" and positions. The infos of games that go on are
    empty. `seed(s)` seeds the next `reset()` (one
    generator for all games, seeded with s). Wrap it in SB3's `VecMonitor` for episode returns.
    `starts` is a `corner_env.starts.BatchedStartSampler` and `engine` builds the games' batch
    (`BatchedGame`, or `corner_env.pymunk_games.PymunkGames` for the pymunk env), as for
    `TwoRoleVectorEnv`.

    After each step `games` is the batch (the games' state, ended ones already restarted) and
    `step_rewards` the step's rewards in float64, before SB3's float32: a wrapper that adds to
    them (`training.layers.vec_envs.VecValueShaping`) rounds the sum once, as a DummyVecEnv rounds
    a single env's shaped reward.
    """

    def __init__(
        self,
        role: Role,
        opponent: BatchedPlayer,
        *,
        n_games: int,
        config: GameConfig | None = None,
        seed: int | None = None,
        starts: BatchedStartSampler | None = None,
        engine: Callable[..., GameBatch] = BatchedGame,
    ) -> None:
        self.vector = RoleVectorEnv(
            role, opponent, n_games=n_games, config=config, seed=seed, starts=starts, engine=engine
        )
        self.render_mode = None
        super().__init__(
            self.vector.num_envs,
            self.vector.single_observation_space,
            self.vector.single_action_space,
        )
        self._actions: np.ndarray | None = None
        self.step_rewards = np.zeros(self.num_envs)

    @property
    def config(self) -> GameConfig:
        return self.vector.config

    @property
    def games(self) -> GameBatch:
        """The games' batch: every game's positions, steps, line of sight and game now."""
        return self.vector.game.games

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        observations, _ = self.vector.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise ValueError("call step_async(actions) before step_wait()")
        observations, rewards, terminations, truncations, infos = self.vector.step(self._actions)
        self.step_rewards = rewards
        dones = terminations | truncations
        # Empty dicts for the games that go on: SB3 reads infos only where a game ended (and
        # VecMonitor adds its "episode" there); thousands of full dicts a step would cost more
        # than the step itself.
        game_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if "final_obs" in infos:
            final = infos["final_info"]
            for game in np.flatnonzero(dones):
                game_infos[game] = {
                    "los": bool(final["los"][game]),
                    "time": float(final["time"][game]),
                    "outcome": final["outcome"][game],
                    "pursuer_position": tuple(final["pursuer_position"][game].tolist()),
                    "evader_position": tuple(final["evader_position"][game].tolist()),
                    "TimeLimit.truncated": bool(truncations[game] and not terminations[game]),
                    "terminal_observation": infos["final_obs"][game],
                }
        return observations, rewards.astype(np.float32), dones, game_infos

    def close(self) -> None:
        """Close the game batch where it has processes to end (`ProcessPymunkGames`)."""
        close = getattr(self.games, "close", None)
        if callable(close):
            close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the vector env, once per game asked for (the games share it)."""
        return [getattr(self.vector, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector env (shared by every game)."""
        setattr(self.vector, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the vector env once per game asked for."""
        method = getattr(self.vector, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """No game is wrapped: there are no single envs inside."""
        return [False for _ in self._get_indices(indices)]
