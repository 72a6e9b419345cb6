"""`PymunkGames`: N pymunk envs behind the batched engine's interface, a single game being a batch
of one.

The vector envs of `corner_env.vector` and `corner_env.vector_sb3` play their games in a *game
batch*: `BatchedGame` (the numba engine) or `PymunkGames` (one `corner_env.corner_tracking.raw_env`
per game, stepped one after the other), with the same `reset(games, seed=..., pursuer=...,
evader=..., configs=...)`, `step(pursuer_actions, evader_actions) -> BatchedStep`,
`observations()`, `infos()` and state properties (`GameBatch`). Every layer of the training
scripts sits on those vector envs, so it runs on the pymunk env and on the engine alike, and the
two agree step for step wherever the starts are given (tests/test_pymunk_games.py).

They differ in one thing only: the starts each draws itself, where none are given. The engine
draws all games' from one generator; here game g's env draws its own, with the env's own start
rule, its generator seeded seed + g (by the constructor's seed at the game's first reset, or by
`reset(seed=...)`), as env g of SB3's `DummyVecEnv` seeded seed. Both are the env's start
distribution.

>>> import numpy as np
>>> from corner_env.pymunk_games import PymunkGames
>>> games = PymunkGames(2, seed=0)
>>> games.reset(pursuer=[(3.0, -4.0), (4.0, -1.0)], evader=[(2.0, 3.0), (3.0, 2.0)]).shape
(2, 10)
>>> games.step(np.zeros((2, 2)), np.zeros((2, 2))).rewards.tolist()
[0.05, 0.05]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from corner_env.batched import (
    MAX_GAMES,
    BatchedStep,
    _check_seed,
    _commands,
    _read_only,
    checked_configs,
    game_index,
)
from corner_env.config import GameConfig
from corner_env.corner_tracking import raw_env
from corner_env.rules import EVADER, OUTCOMES, PURSUER, RUNNING

__all__ = ["GameBatch", "PymunkGames"]


class GameBatch(Protocol):
    """What the vector envs need of a batch of games: `BatchedGame`'s interface."""

    @property
    def config(self) -> GameConfig: ...
    @property
    def configs(self) -> tuple[GameConfig, ...]: ...
    @property
    def n_games(self) -> int: ...
    @property
    def pursuer(self) -> np.ndarray: ...
    @property
    def evader(self) -> np.ndarray: ...
    @property
    def pursuer_start(self) -> np.ndarray: ...
    @property
    def evader_start(self) -> np.ndarray: ...
    @property
    def steps(self) -> np.ndarray: ...
    @property
    def los(self) -> np.ndarray: ...
    @property
    def outcome(self) -> np.ndarray: ...
    @property
    def running(self) -> np.ndarray: ...

    def reset(
        self,
        games: ArrayLike | None = None,
        *,
        seed: int | None = None,
        pursuer: ArrayLike | None = None,
        evader: ArrayLike | None = None,
        configs: Sequence[GameConfig] | None = None,
    ) -> np.ndarray: ...

    def step(self, pursuer_actions: ArrayLike, evader_actions: ArrayLike) -> BatchedStep: ...

    def observations(self) -> np.ndarray: ...


def _env_of(config: GameConfig) -> raw_env:
    return raw_env(**{f.name: getattr(config, f.name) for f in fields(GameConfig)})


class PymunkGames:
    """N games of corner tracking, each a pymunk env; `BatchedGame`'s interface and rules of
    input (see the module docstring for the one difference, the starts drawn where none are
    given). State, one row per game, as `BatchedGame`'s (read-only views)."""

    def __init__(
        self, n_games: int, config: GameConfig | None = None, *, seed: int | None = None
    ) -> None:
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
        self._seed = seed
        self._envs = [_env_of(self._config) for _ in range(n)]
        self._configs = [self._config] * n
        self._observations = np.zeros((n, 10), dtype=np.float32)
        self._positions = np.zeros((n, 2, 2))
        self._starts = np.zeros((n, 2, 2))
        self._steps = np.zeros(n, dtype=np.int64)
        self._los = np.ones(n, dtype=bool)
        self._outcome = np.zeros(n, dtype=np.int8)
        self._was_reset = np.zeros(n, dtype=bool)

    @property
    def config(self) -> GameConfig:
        """The base game: every game's until a `reset(configs=...)` gives one another."""
        return self._config

    @property
    def configs(self) -> tuple[GameConfig, ...]:
        """The `GameConfig` each game plays, one per game."""
        return tuple(self._configs)

    @property
    def n_games(self) -> int:
        return self._n

    @property
    def pursuer(self) -> np.ndarray:
        return _read_only(self._positions[:, 0])

    @property
    def evader(self) -> np.ndarray:
        return _read_only(self._positions[:, 1])

    @property
    def pursuer_start(self) -> np.ndarray:
        return _read_only(self._starts[:, 0])

    @property
    def evader_start(self) -> np.ndarray:
        return _read_only(self._starts[:, 1])

    @property
    def steps(self) -> np.ndarray:
        return _read_only(self._steps)

    @property
    def los(self) -> np.ndarray:
        return _read_only(self._los)

    @property
    def outcome(self) -> np.ndarray:
        return _read_only(self._outcome)

    @property
    def running(self) -> np.ndarray:
        return self._was_reset & (self._outcome == RUNNING)

    @property
    def envs(self) -> tuple[raw_env, ...]:
        """Each game's pymunk env (a game that restarts in another game gets a new one)."""
        return tuple(self._envs)

    def reset(
        self,
        games: ArrayLike | None = None,
        *,
        seed: int | None = None,
        pursuer: ArrayLike | None = None,
        evader: ArrayLike | None = None,
        configs: Sequence[GameConfig] | None = None,
    ) -> np.ndarray:
        """Start new episodes in `games`, as `BatchedGame.reset`: given starts ((k, 2) each) or
        each game's env's own draw (its generator reseeded seed + g by `seed`), `configs` the
        reset games' games from now on. A bad start or config raises ValueError naming the game,
        and nothing changes. Returns the observations of all games, (N, 10)."""
        _check_seed(seed)
        index = game_index(games, self._n)
        new_configs = checked_configs(configs, index, self._config, self._configs)
        given = {
            agent: self._given(agent, value, len(index))
            for agent, value in ((PURSUER, pursuer), (EVADER, evader))
        }
        # Each game restarts in a fresh env (given its old generator), kept only once every
        # game's reset has passed: a refused start leaves every game as it was.
        fresh = []
        for k, game in enumerate(index.tolist()):
            env = _env_of(new_configs[k])
            first = not self._was_reset[game] and self._seed is not None
            game_seed = seed + game if seed is not None else self._seed + game if first else None
            if game_seed is None:
                env.np_random = _copy(self._envs[game].np_random)
            options = {
                agent: tuple(xy[k].tolist()) for agent, xy in given.items() if xy is not None
            }
            try:
                observations, infos = env.reset(seed=game_seed, options=options or None)
            except ValueError as error:
                raise ValueError(f"game {game}: {error}") from None
            fresh.append((env, observations[PURSUER], infos[PURSUER]))
        for k, (game, (env, observation, info)) in enumerate(zip(index, fresh, strict=True)):
            self._envs[game].close()
            self._envs[game] = env
            self._configs[game] = new_configs[k]
            self._record(game, observation, info)
        self._starts[index] = self._positions[index]
        self._steps[index] = 0
        self._was_reset[index] = True
        return self.observations()

    def step(self, pursuer_actions: ArrayLike, evader_actions: ArrayLike) -> BatchedStep:
        """Step every game's env with its row of the actions, as `BatchedGame.step` (every game
        running, bad input refused by name before any game moves)."""
        not_running = np.flatnonzero(~self.running)
        if not_running.size:
            game = int(not_running[0])
            state = "was never reset" if not self._was_reset[game] else "is over"
            raise ValueError(f"game {game} {state}; reset it before stepping")
        _commands(PURSUER, pursuer_actions, self._n)  # checked as the engine checks them
        _commands(EVADER, evader_actions, self._n)
        pursuers = np.asarray(pursuer_actions, dtype=np.float64)
        evaders = np.asarray(evader_actions, dtype=np.float64)
        rewards = np.empty(self._n)
        terminated = np.empty(self._n, dtype=bool)
        truncated = np.empty(self._n, dtype=bool)
        for game, env in enumerate(self._envs):
            observations, reward, terminations, truncations, infos = env.step(
                {PURSUER: pursuers[game], EVADER: evaders[game]}
            )
            self._record(game, observations[PURSUER], infos[PURSUER])
            self._steps[game] += 1
            rewards[game] = reward[PURSUER]
            terminated[game] = terminations[PURSUER]
            truncated[game] = truncations[PURSUER]
        return BatchedStep(self.observations(), rewards, terminated, truncated)

    def observations(self) -> np.ndarray:
        """(N, 10) float32: each game's observation, its env's."""
        return self._observations.copy()

    def infos(self, games: ArrayLike | None = None) -> list[dict[str, Any]]:
        """The info dict of each game in `games` (all if None), as the envs give them."""
        dt = self._config.dt
        return [
            {
                "los": bool(self._los[g]),
                "time": int(self._steps[g]) * dt,
                "outcome": OUTCOMES[int(self._outcome[g])],
                "pursuer_position": tuple(self._positions[g, 0].tolist()),
                "evader_position": tuple(self._positions[g, 1].tolist()),
            }
            for g in game_index(games, self._n).tolist()
        ]

    # ----------------------------------------------------------------------------------------

    def _record(self, game: int, observation: np.ndarray, info: dict[str, Any]) -> None:
        self._observations[game] = observation
        self._positions[game] = (info["pursuer_position"], info["evader_position"])
        self._los[game] = info["los"]
        self._outcome[game] = OUTCOMES.index(info["outcome"])

    @staticmethod
    def _given(agent: str, value: ArrayLike | None, k: int) -> np.ndarray | None:
        if value is None:
            return None
        try:
            xy = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{agent} starts must be numbers, got {value!r}") from None
        if xy.shape != (k, 2):
            raise ValueError(
                f"{agent} starts must have shape ({k}, 2), one row per reset game, "
                f"got shape {xy.shape}"
            )
        return xy


def _copy(generator: np.random.Generator) -> np.random.Generator:
    """A generator in `generator`'s state, apart from it."""
    twin = np.random.Generator(type(generator.bit_generator)())
    twin.bit_generator.state = generator.bit_generator.state
    return twin
