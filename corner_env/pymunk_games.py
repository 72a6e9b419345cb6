"""`PymunkGames`: N pymunk envs behind the batched engine's interface, a single game being a batch
of one (and `ProcessPymunkGames`, the same in worker processes).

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
distribution. `ProcessPymunkGames` is `PymunkGames` with its games stepped in worker processes.

>>> import numpy as np
>>> from corner_env.pymunk_games import PymunkGames
>>> games = PymunkGames(2, seed=0)
>>> games.reset(pursuer=[(3.0, -4.0), (4.0, -1.0)], evader=[(2.0, 3.0), (3.0, 2.0)]).shape
(2, 10)
>>> games.step(np.zeros((2, 2)), np.zeros((2, 2))).rewards.tolist()
[0.05, 0.05]
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from corner_env.batched import (
    MAX_GAMES,
    BatchedStep,
    BatchState,
    _check_seed,
    _commands,
    _read_only,
    checked_configs,
    game_index,
)
from corner_env.config import GameConfig
from corner_env.corner_tracking import raw_env
from corner_env.rules import EVADER, OBSERVATION_SIZE, OUTCOMES, PURSUER, RUNNING

__all__ = ["GameBatch", "ProcessPymunkGames", "PymunkGames"]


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


class _RefusedStart(ValueError):
    """A start a game's env refused: ValueError naming the game, which a worker of
    `ProcessPymunkGames` hands on with the game's number in the whole batch."""

    def __init__(self, game: int, message: str) -> None:
        super().__init__(f"game {game}: {message}")
        self.game, self.message = game, message


class PymunkGames(BatchState):
    """N games of corner tracking, each a pymunk env; `BatchedGame`'s interface and rules of
    input (see the module docstring for the one difference, the starts drawn where none are
    given). State, one row per game, as `BatchedGame`'s (read-only views)."""

    def __init__(
        self, n_games: int, config: GameConfig | None = None, *, seed: int | None = None
    ) -> None:
        super().__init__(n_games, config, seed)
        self._seed = seed
        self._envs = [raw_env.from_config(self._config) for _ in range(self._n)]
        self._observations = np.zeros((self._n, OBSERVATION_SIZE), dtype=np.float32)

    @property
    def config(self) -> GameConfig:
        """The base game: every game's until a `reset(configs=...)` gives one another."""
        return self._config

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
            env = raw_env.from_config(new_configs[k])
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
                raise _RefusedStart(game, str(error)) from None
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


class ProcessPymunkGames:
    """`PymunkGames` in worker processes: the N games split into `processes` shares of
    consecutive games, each stepped by a `PymunkGames` of its own in its process, at once.
    The same games as one `PymunkGames` of the same seed, game for game (game g's env seeded
    seed + g), and the same interface and refusals: input is checked here before any worker
    sees it, and a reset that a worker refuses is undone in the workers that took it. The
    workers start from `context` (a `multiprocessing` context; its default one if None), so a
    caller picks the start method and what signals they ignore; `close()` ends them.
    """

    def __init__(
        self,
        n_games: int,
        config: GameConfig | None = None,
        *,
        seed: int | None = None,
        processes: int = 2,
        context: Any = None,
    ) -> None:
        if (
            isinstance(n_games, bool)
            or not isinstance(n_games, (int, np.integer))
            or not 1 <= n_games <= MAX_GAMES
        ):
            raise ValueError(f"n_games must be a whole number in [1, {MAX_GAMES}], got {n_games!r}")
        if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
            raise ValueError(f"processes must be a whole number >= 1, got {processes!r}")
        _check_seed(seed)
        if config is not None and not isinstance(config, GameConfig):
            raise ValueError(f"config must be a GameConfig or None, got {config!r}")
        self._config = config if config is not None else GameConfig()
        self._n = int(n_games)
        self._shares = [s for s in np.array_split(np.arange(self._n), processes) if s.size]
        context = context if context is not None else multiprocessing.get_context()
        self._pipes = []
        self._workers = []
        for share in self._shares:
            first = int(share[0])
            ours, theirs = context.Pipe()
            worker = context.Process(
                target=_serve,
                args=(theirs, share.size, self._config, None if seed is None else seed + first),
                daemon=True,
            )
            worker.start()
            theirs.close()
            self._pipes.append(ours)
            self._workers.append(worker)
        self._configs = [self._config] * self._n
        self._state = _gather([self._ask(k, "state") for k in range(len(self._shares))])

    # The state, as PymunkGames' (read-only views of the workers' last report).
    config = PymunkGames.config
    n_games = PymunkGames.n_games
    configs = PymunkGames.configs

    @property
    def pursuer(self) -> np.ndarray:
        return _read_only(self._state["positions"][:, 0])

    @property
    def evader(self) -> np.ndarray:
        return _read_only(self._state["positions"][:, 1])

    @property
    def pursuer_start(self) -> np.ndarray:
        return _read_only(self._state["starts"][:, 0])

    @property
    def evader_start(self) -> np.ndarray:
        return _read_only(self._state["starts"][:, 1])

    @property
    def steps(self) -> np.ndarray:
        return _read_only(self._state["steps"])

    @property
    def los(self) -> np.ndarray:
        return _read_only(self._state["los"])

    @property
    def outcome(self) -> np.ndarray:
        return _read_only(self._state["outcome"])

    @property
    def running(self) -> np.ndarray:
        return self._state["was_reset"] & (self._state["outcome"] == RUNNING)

    def reset(
        self,
        games: ArrayLike | None = None,
        *,
        seed: int | None = None,
        pursuer: ArrayLike | None = None,
        evader: ArrayLike | None = None,
        configs: Sequence[GameConfig] | None = None,
    ) -> np.ndarray:
        """`PymunkGames.reset`, each share's games in its worker."""
        _check_seed(seed)
        index = game_index(games, self._n)
        new_configs = checked_configs(configs, index, self._config, self._configs)
        given = {
            agent: PymunkGames._given(agent, value, len(index))
            for agent, value in ((PURSUER, pursuer), (EVADER, evader))
        }
        taken = []
        try:
            for k, share in enumerate(self._shares):
                rows = np.flatnonzero(np.isin(index, share))
                if not rows.size:
                    continue
                first = int(share[0])
                self._ask(
                    k,
                    "reset",
                    dict(
                        games=index[rows] - first,
                        seed=None if seed is None else seed + first,
                        configs=[new_configs[r] for r in rows.tolist()],
                        **{a: None if xy is None else xy[rows] for a, xy in given.items()},
                    ),
                    first,
                )
                taken.append(k)
        except ValueError:
            for k in taken:  # the reset is all or nothing
                self._ask(k, "undo")
            raise
        for k, game in enumerate(index.tolist()):
            self._configs[game] = new_configs[k]
        self._state = _gather([self._ask(k, "state") for k in range(len(self._shares))])
        return self.observations()

    def step(self, pursuer_actions: ArrayLike, evader_actions: ArrayLike) -> BatchedStep:
        """`PymunkGames.step`, the shares stepped in their workers at once."""
        not_running = np.flatnonzero(~self.running)
        if not_running.size:
            game = int(not_running[0])
            state = "was never reset" if not self._state["was_reset"][game] else "is over"
            raise ValueError(f"game {game} {state}; reset it before stepping")
        _commands(PURSUER, pursuer_actions, self._n)
        _commands(EVADER, evader_actions, self._n)
        pursuers = np.asarray(pursuer_actions, dtype=np.float64)
        evaders = np.asarray(evader_actions, dtype=np.float64)
        for pipe, share in zip(self._pipes, self._shares, strict=True):
            pipe.send(("step", (pursuers[share], evaders[share])))
        replies = [self._reply(k) for k in range(len(self._shares))]
        self._state = _gather([state for _, state in replies])
        return BatchedStep(
            self.observations(),
            *(np.concatenate([getattr(step, name) for step, _ in replies]) for name in _FLAGS),
        )

    def observations(self) -> np.ndarray:
        return self._state["observations"].copy()

    def close(self) -> None:
        """End the workers (idempotent)."""
        for pipe, worker in zip(self._pipes, self._workers, strict=True):
            try:
                pipe.send(("close", None))
            except OSError:
                pass  # it has ended already
            worker.join(timeout=5)
            if worker.is_alive():
                worker.terminate()
            pipe.close()
        self._pipes, self._workers, self._shares = [], [], []

    def _ask(self, k: int, command: str, args: Any = None, first: int = 0) -> Any:
        self._pipes[k].send((command, args))
        return self._reply(k, first)

    def _reply(self, k: int, first: int = 0) -> Any:
        status, value = self._pipes[k].recv()
        if status == "refused":  # the worker's game index, as this batch numbers it
            local, message = value
            raise ValueError(f"game {first + local}: {message}")
        return value


_FLAGS = ("rewards", "terminated", "truncated")


def _serve(pipe: Any, n_games: int, config: GameConfig, seed: int | None) -> None:
    """A `ProcessPymunkGames` worker: its share's `PymunkGames`, at the pipe's commands."""
    games = PymunkGames(n_games, config, seed=seed)
    saved = _snapshot(games)
    while True:
        try:
            command, args = pipe.recv()
        except EOFError:  # the batch is gone without a close (its process ended)
            return
        if command == "close":
            return
        if command == "state":
            pipe.send(("ok", _report(games)))
        elif command == "step":
            step = games.step(*args)
            pipe.send(("ok", (step, _report(games))))
        elif command == "undo":
            _restore(games, saved)
            pipe.send(("ok", None))
        elif command == "reset":
            saved = _snapshot(games)
            try:
                games.reset(**args)
            except _RefusedStart as refused:
                pipe.send(("refused", (refused.game, refused.message)))
            else:
                pipe.send(("ok", None))


def _report(games: PymunkGames) -> dict[str, np.ndarray]:
    return {
        "observations": games._observations.copy(),
        "positions": games._positions.copy(),
        "starts": games._starts.copy(),
        "steps": games._steps.copy(),
        "los": games._los.copy(),
        "outcome": games._outcome.copy(),
        "was_reset": games._was_reset.copy(),
    }


def _gather(reports: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {name: np.concatenate([r[name] for r in reports]) for name in reports[0]}


def _snapshot(games: PymunkGames) -> tuple[Any, ...]:
    """What a reset changes: the envs (a reset puts new ones in), the configs, the state."""
    return (list(games._envs), list(games._configs), _report(games))


def _restore(games: PymunkGames, saved: tuple[Any, ...]) -> None:
    envs, configs, state = saved
    games._envs, games._configs = list(envs), list(configs)
    for name, value in state.items():
        getattr(games, f"_{name}")[...] = value
