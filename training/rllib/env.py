"""The parallel game as an RLlib `MultiAgentEnv` (`training.rllib.self_play` trains on it).

Its own module, so that the self-play tool loads Ray only once its arguments are good.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from corner_env import GameConfig, raw_env
from corner_env.rules import EVADER, PURSUER
from policies.starts import draw_winnable_start
from training.args import GameArgs
from training.players.registry import make_player


class CornerTrackingMultiAgentEnv(MultiAgentEnv):
    """The parallel game as an RLlib `MultiAgentEnv`, with the roles not learned played inside.

    `env_config`: "game", the fields of `GameArgs` (the game and its start rule), and "fixed",
    {role: player spec} for each role held fixed (made by `training.players.registry.make_player`,
    acting from its own observation). The learning roles are the env's agents. Each
    `reset(seed=...)` reseeds the start generator, so the same seed gives the same start and, with
    the same actions, the same episode bit for bit.
    """

    def __init__(self, env_config: dict[str, Any] | None = None) -> None:
        super().__init__()
        env_config = dict(env_config or {})
        game = GameArgs(**env_config.get("game", {}))
        self.config: GameConfig = game.config()
        self._rule = game.start_rule()
        self._game = raw_env.from_config(self.config)
        self._fixed = {
            role: make_player(spec, role, self.config, seed=0)
            for role, spec in dict(env_config.get("fixed", {})).items()
        }
        learning = [role for role in (PURSUER, EVADER) if role not in self._fixed]
        if not learning:
            raise ValueError("at least one role must learn: both are fixed")
        self.possible_agents = learning
        self.agents = list(learning)
        self.observation_spaces = {a: self._game.observation_space(a) for a in learning}
        self.action_spaces = {a: self._game.action_space(a) for a in learning}
        self._rng = np.random.default_rng()
        self._observations: dict[str, np.ndarray] = {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if options is None and self._rule is not None:
            pursuer, evader, _ = draw_winnable_start(self._rng, self.config, self._rule)
            options = {"pursuer": pursuer, "evader": evader}
        # The env's own random start comes from its generator, seeded from ours.
        env_seed = int(self._rng.integers(2**31)) if options is None else None
        self._observations, infos = self._game.reset(seed=env_seed, options=options)
        for player in self._fixed.values():
            if hasattr(player, "reset"):
                player.reset()
        self.agents = list(self.possible_agents)
        return self._learning(self._observations), self._learning(infos)

    def step(self, action_dict: dict[str, Any]) -> tuple[dict[str, Any], ...]:
        actions = {role: np.asarray(a, np.float32) for role, a in action_dict.items()}
        for role, player in self._fixed.items():
            actions[role] = player(self._observations[role])
        self._observations, rewards, terminations, truncations, infos = self._game.step(actions)
        terminated = {**self._learning(terminations), "__all__": any(terminations.values())}
        truncated = {**self._learning(truncations), "__all__": any(truncations.values())}
        # `agents` stays as it is on the last step: RLlib's env check (on every env runner's
        # start, with random actions) refuses final observations of agents no longer listed,
        # and a game may end on its first step; `__all__` is what ends the episode.
        return (
            self._learning(self._observations),
            self._learning(rewards),
            terminated,
            truncated,
            self._learning(infos),
        )

    def _learning(self, per_agent: dict[str, Any]) -> dict[str, Any]:
        return {a: per_agent[a] for a in self.possible_agents if a in per_agent}
