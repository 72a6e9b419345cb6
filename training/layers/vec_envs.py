"""The training env as one SB3 VecEnv (`make_vec_env`): the training layers over
`corner_env.vector_sb3.RoleVecEnv`, whose games are a pymunk env each (`--vec-env pymunk`,
`corner_env.pymunk_games.PymunkGames`; `subproc`: the same in worker processes,
`ProcessPymunkGames`) or the batched engine's (`--vec-env batched`).

Every layer is written once, over the game batch's interface, so a feature exists on both by
construction and the two play the same games (tests/test_batched_training.py): the starts
(`policies.BatchedWinnableStarts`, `training.layers.starts.HardStarts`), drawn games
(`DrawnGameStarts`, `DrawnGameOpponents`, `VecGameParameters`), the canonical frame
(`VecCanonicalFrame`), heading actions (`VecHeadingActions`), `VecMonitor` and value shaping
(`VecValueShaping`), in that order."""

from __future__ import annotations

import functools
import math
import multiprocessing
import signal
import threading
from collections.abc import Callable, Sequence
from multiprocessing import forkserver
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn

from corner_env import GameConfig, Role, check_role, other_role
from corner_env.batched import BatchedGame
from corner_env.geometry import reflect_across_bisector
from corner_env.pymunk_games import GameBatch, ProcessPymunkGames, PymunkGames
from corner_env.vector_sb3 import RoleVecEnv
from policies.starts import BatchedWinnableStarts
from training.args import GameArgs, VecEnvKind
from training.layers.game_randomisation import (
    DrawnGameStarts,
    GameDraw,
    game_observation_space,
    game_parameters,
    observe_game,
)
from training.layers.starts import HardStarts
from training.layers.wrappers import (
    as_heading,
    heading_space,
    to_canonical,
    value_potentials,
)
from training.players.model_players import spec_sees_game
from training.players.registry import OpponentPool, batched_pool

# The game batches `make_vec_env` plays in, by --vec-env ("dummy": the pymunk path's old name,
# which the shipped models' recorded commands give).
ENGINES: dict[str, Callable[..., GameBatch]] = {
    "pymunk": PymunkGames,
    "dummy": PymunkGames,
    "batched": BatchedGame,
}


def _start_forkserver_deaf_to_ctrl_c() -> None:
    """Start multiprocessing's forkserver, unless it runs already, with Ctrl-C ignored, so that
    it and every worker it forks ignore it from birth: the trainer alone handles a Ctrl-C. (A
    worker's own `signal()` call comes after its imports, and a Ctrl-C to the terminal's process
    group during them printed a traceback per worker.) An ignored signal stays ignored through
    fork and exec, and the forkserver hands its workers the handlers it started with. The cost:
    a Ctrl-C in the few milliseconds of the fork and exec is lost (blocking it instead would not
    do: numpy's BLAS thread would take it)."""
    if threading.current_thread() is not threading.main_thread():
        return  # signal() works in the main thread only; the workers' own call stays
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


def make_vec_env(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    *,
    n_envs: int,
    seed: int,
    vec_env: VecEnvKind = "pymunk",
    heading_actions: bool = False,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
    game_draw: GameDraw | None = None,
    hard_start_share: float = 0.0,
    heading_bound: float = 1.0,
) -> Any:
    """`n_envs` games of the single-agent game for `role`, as one SB3 VecEnv: the training
    layers over `RoleVecEnv` (`make_role_vec_env`), whose games are a pymunk env each ("pymunk",
    or its old name "dummy"), the same in a worker process each ("subproc",
    `ProcessPymunkGames`; its workers ignore Ctrl-C, which is the trainer's) or the batched
    engine's ("batched"). All give the same games; benchmarks/bench_training.py times them.
    """
    if n_envs < 1:
        raise ValueError(f"n_envs must be a whole number >= 1, got {n_envs}")
    if vec_env == "subproc":
        _start_forkserver_deaf_to_ctrl_c()
        engine: Callable[..., GameBatch] = functools.partial(
            ProcessPymunkGames, processes=n_envs, context=multiprocessing.get_context("forkserver")
        )
    elif vec_env in ENGINES:
        engine = ENGINES[vec_env]
    else:
        raise ValueError(
            f"vec_env must be 'pymunk', 'batched', 'subproc' or 'dummy' (pymunk's old name), "
            f"got {vec_env!r}"
        )
    return make_role_vec_env(
        role,
        opponents,
        game,
        n_games=n_envs,
        seed=seed,
        engine=engine,
        heading_actions=heading_actions,
        canonical_frame=canonical_frame,
        shaping_gamma=shaping_gamma,
        game_draw=game_draw,
        hard_start_share=hard_start_share,
        heading_bound=heading_bound,
    )


def make_role_vec_env(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    *,
    n_games: int,
    seed: int,
    engine: Callable[..., GameBatch] = BatchedGame,
    heading_actions: bool = False,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
    game_draw: GameDraw | None = None,
    hard_start_share: float = 0.0,
    heading_bound: float = 1.0,
) -> Any:
    """`n_games` games for `role` in `engine`'s batch (`BatchedGame`, or `PymunkGames` for a
    pymunk env per game), as one SB3 VecEnv: `RoleVecEnv` and the training layers over it.

    Game g has its opponent pool (`batched_pool`), its winnable starts (`BatchedWinnableStarts`)
    and their generators seeded seed + g, then the canonical frame, heading actions,
    `VecMonitor` (unshaped returns) and value shaping in that order. A `hard_start_share`
    replays that share of the starts from the hardest ones (`HardStarts`, which needs winnable
    starts). With `game_draw`, every game draws its game at each start (`DrawnGameStarts`), its
    opponents are made for that game (`DrawnGameOpponents`) and the learner sees the game's
    parameters after the canonical frame (`VecGameParameters`).
    """
    config = game.config()
    rule = game.start_rule()
    starts: Any = None if rule is None else BatchedWinnableStarts(config, n_games, rule, seed=seed)
    if game_draw is not None:
        if hard_start_share:
            raise ValueError(
                "hard_start_share replays starts of one game: give no game draw with it (or a "
                "share of 0)"
            )
        starts = DrawnGameStarts(game_draw, config, n_games, rule, seed=seed)
        opponent: Any = DrawnGameOpponents(
            opponents, other_role(role), starts.configs, n_games, seed
        )
    else:
        opponent = batched_pool(opponents, other_role(role), config, n_games, seed)
    if hard_start_share:
        if starts is None:
            raise ValueError(
                "hard_start_share replays winnable starts (rated by t_f*): give --winnable-starts"
            )
        starts = HardStarts(starts, role, hard_start_share, seed=seed)
    venv: Any = RoleVecEnv(
        role, opponent, n_games=n_games, config=config, seed=seed, starts=starts, engine=engine
    )
    if canonical_frame:
        venv = VecCanonicalFrame(venv)
    if game_draw is not None:
        venv = VecGameParameters(venv)
    if heading_actions:
        venv = VecHeadingActions(venv, heading_bound)
    venv = VecMonitor(venv)
    if shaping_gamma is not None:
        venv = VecValueShaping(venv, role, shaping_gamma)
    return venv


class VecHeadingActions(VecEnvWrapper):
    """Every game's action scaled to unit length (zero stays zero): the learner picks a heading
    and its agent runs at top speed. `HeadingActions` (`as_heading`) of each row, for a VecEnv,
    in the same action space (`heading_space`)."""

    def __init__(self, venv: VecEnv, bound: float = 1.0) -> None:
        super().__init__(venv, action_space=heading_space(bound))

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(as_heading(actions))

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        return self.venv.step_wait()


class VecCanonicalFrame(VecEnvWrapper):
    """`CanonicalFrame` in every game of a VecEnv: a game whose pursuer is in the upper component
    is seen reflected across S*'s bisector (`to_canonical`, its terminal observation too) and
    its action is reflected back, game by game, each about its own game's corner (the game
    batch's `configs`, which drawn games change at restarts); the observation space widened as
    there."""

    def __init__(self, venv: VecEnv) -> None:
        space = venv.observation_space
        low, high = space.low.copy(), space.high.copy()
        low[:8], high[:8] = -math.sqrt(2.0), math.sqrt(2.0)
        super().__init__(venv, gymnasium.spaces.Box(low, high, dtype=np.float32))
        self.engine = _role_vec_env(venv, "VecCanonicalFrame")
        self._mirrored = np.zeros(self.num_envs, dtype=bool)
        self._angles = self._corner_angles()

    def _corner_angles(self) -> np.ndarray:
        return np.array([config.corner_angle for config in self.engine.games.configs])

    def reset(self) -> np.ndarray:
        observations = self.venv.reset()
        self._angles = self._corner_angles()
        observations, self._mirrored = _to_canonical(observations, self._angles)
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        mirrored = self._mirrored
        if mirrored.any():
            # A reflected action is float32 (as CanonicalFrame's), the others go on as they came.
            actions = np.array(actions)
            for angle in np.unique(self._angles[mirrored]).tolist():
                games = mirrored & (self._angles == angle)
                actions[games] = reflect_across_bisector(actions[games], angle).astype(np.float32)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        for game in np.flatnonzero(dones):  # in the game that ended
            final, _ = to_canonical(infos[game]["terminal_observation"], self._angles[game])
            infos[game] = {**infos[game], "terminal_observation": final}
        if dones.any():
            self._angles = self._corner_angles()
        observations, self._mirrored = _to_canonical(observations, self._angles)
        return observations, rewards, dones, infos


def _to_canonical(observations: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`to_canonical` of each row about its own corner angle, (N,) `angles`."""
    first = float(angles[0])
    if (angles == first).all():  # one game for all: one call, as before drawn games
        canonical, mirrored = to_canonical(observations, first)
        return canonical, np.asarray(mirrored)
    canonical, mirrored = np.array(observations, dtype=np.float32), np.zeros(len(angles), bool)
    for angle in np.unique(angles).tolist():
        games = angles == angle
        canonical[games], mirrored[games] = to_canonical(observations[games], angle)
    return canonical, mirrored


def _role_vec_env(venv: VecEnv, layer: str) -> RoleVecEnv:
    """The `RoleVecEnv` at the core of `venv`, whose game batch `layer` reads; TypeError if
    there is none."""
    engine = venv.unwrapped
    if not isinstance(engine, RoleVecEnv):
        raise TypeError(f"{layer} needs a RoleVecEnv (a game batch) inside, got {engine!r}")
    return engine


class VecGameParameters(VecEnvWrapper):
    """Every game's observation followed by its game's parameters (`observe_game`, the
    observation space `game_observation_space`), read from the game batch's `configs`: the
    terminal observation of a game that ended with those of the game it ended in."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv, game_observation_space(venv.observation_space))
        self.engine = _role_vec_env(venv, "VecGameParameters")
        self._parameters = self._now(np.arange(self.num_envs))

    def _now(self, games: np.ndarray) -> np.ndarray:
        configs = self.engine.games.configs
        return np.array([game_parameters(configs[g]) for g in games.tolist()]).reshape(-1, 3)

    def reset(self) -> np.ndarray:
        observations = self.venv.reset()
        self._parameters = self._now(np.arange(self.num_envs))
        return observe_game(observations, self._parameters)

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones)
        for game in ended:
            final = observe_game(infos[game]["terminal_observation"], self._parameters[game])
            infos[game] = {**infos[game], "terminal_observation": final}
        self._parameters[ended] = self._now(ended)
        return observe_game(observations, self._parameters), rewards, dones, infos


class DrawnGameOpponents:
    """The opponents of drawn games, a batched player (`corner_env.vector`'s opponents): each
    game, at each of its starts, gets an `OpponentPool` of `specs` made for the game it now
    plays (`configs(games)`, the `DrawnGameStarts` sampler's), seeded from a generator of the
    game's own ((seed, 2, g)), so that the analytic players plan in that game. One Python call
    per game and step, as `PerGamePlayers`. ValueError for an opponent that is a model trained
    on the game's parameters: a pool feeds its players the env's 10 numbers."""

    def __init__(
        self,
        specs: Sequence[str],
        role: Role,
        configs: Callable[[np.ndarray], Sequence[GameConfig]],
        n_games: int,
        seed: int,
    ) -> None:
        for spec in specs:
            if spec_sees_game(spec):
                raise ValueError(
                    f"opponent {spec!r} was trained on the game's parameters, which training's "
                    f"opponent pools do not feed it yet: give opponents trained without them"
                )
        self.specs = tuple(specs)
        self.role = role
        self.configs = configs
        self.n_games = n_games
        self._rngs = [np.random.default_rng((seed, 2, game)) for game in range(n_games)]
        self.pools: list[OpponentPool | None] = [None] * n_games

    def reset(self, games: np.ndarray, observations: np.ndarray) -> None:
        games = np.asarray(games, dtype=np.int64)
        for game, config in zip(games.tolist(), self.configs(games), strict=True):
            seed = int(self._rngs[game].integers(2**32))
            pool = OpponentPool(self.specs, self.role, config, seed)
            pool.reset()
            self.pools[game] = pool

    def act(self, observations: np.ndarray) -> np.ndarray:
        actions = np.empty((self.n_games, 2), dtype=np.float32)
        for game, pool in enumerate(self.pools):
            if pool is None:
                raise ValueError(f"game {game} has not started: call reset(games, observations)")
            actions[game] = pool.act(observations[game])
        return actions


class VecValueShaping(VecEnvWrapper):
    """Potential-based reward shaping (Ng, Harada & Russell, 1999) with the game's value, in
    every game of a `RoleVecEnv` (at its core, under layers that leave its rewards as they are).

    The potential is V(s) = min(t_f*(p, e), H - t): the tracking time the pursuer can still
    guarantee from the current positions (the planner's value, capped by the time left), 0 once
    sight is lost. Each step adds F = gamma V(s') - V(s) to the pursuer's reward, or takes it
    from the evader's, in the game each plays. Shaping of this form leaves the optimal policies
    unchanged; what it adds is a dense signal: without it an evader that has not yet found an
    escape sees the same return (-H) in every episode, since the pursuer reaches S*.

    V (`value_potentials`) comes from one `game_values` call on every game per step, read from
    the engine's state; a game that ended has V = 0 (terminated, or at the horizon where the cap
    H - t is 0) and goes on from the potential of its new start. The shaped rewards are the
    engine's float64 rewards plus F, rounded to float32 once, as DummyVecEnv rounds a single
    env's. `shaping` holds the last step's terms as added (float64, one per game).
    """

    def __init__(self, venv: VecEnv, role: Role, gamma: float) -> None:
        super().__init__(venv)
        self.engine = _role_vec_env(venv, "VecValueShaping")
        self.sign = 1.0 if check_role(role) == "pursuer" else -1.0
        self.gamma = gamma
        self.config = self.engine.config
        self._potential = np.zeros(self.num_envs)
        self.shaping = np.zeros(self.num_envs)

    def _potentials_now(self) -> np.ndarray:
        games = self.engine.games
        times = games.steps * self.config.dt
        configs = games.configs
        # One game for all (the same object, as a batch without drawn games keeps it, or an
        # equal one): one plan for all.
        if all(config is self.config or config == self.config for config in configs):
            return value_potentials(games.pursuer, games.evader, games.los, times, self.config)
        potentials = np.empty(self.num_envs)
        for config in set(configs):  # drawn games: one plan per game played
            k = np.array([c == config for c in configs])
            potentials[k] = value_potentials(
                games.pursuer[k], games.evader[k], games.los[k], times[k], config
            )
        return potentials

    def reset(self) -> np.ndarray:
        observations = self.venv.reset()
        self._potential = self._potentials_now()
        return observations

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        engine_rewards = self.engine.step_rewards
        if not np.array_equal(rewards, engine_rewards.astype(np.float32)):
            raise ValueError(
                "VecValueShaping must see the RoleVecEnv's own rewards, but a wrapper between "
                "them changed the rewards: put reward wrappers outside VecValueShaping"
            )
        now = self._potentials_now()  # an ended game's is its new start's
        # V = 0 where a game ended: after a termination by definition, and at the horizon
        # because min(t_f*, H - t) = 0 there (so the ended state's positions are not needed).
        reached = np.where(dones, 0.0, now)
        self.shaping = self.sign * (self.gamma * reached - self._potential)
        self._potential = now
        shaped = (engine_rewards + self.shaping).astype(np.float32)
        return observations, shaped, dones, infos
