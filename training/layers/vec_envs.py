"""Vectorised training envs: SB3's DummyVecEnv or SubprocVecEnv over the pymunk env, or the batched
engine (`--vec-env`); and the VecEnv twins of `training.layers.wrappers` for the batched engine.

`make_batched_vec_env` stacks, around `corner_env.vector_sb3.RoleVecEnv`, the same layers in the
same order as `make_env_factory` around each single env (starts, frame, heading, monitor,
shaping), each tested to give what its single-env twin gives under a DummyVecEnv.
"""

from __future__ import annotations

import functools
import math
import os
import signal
import threading
from collections.abc import Callable, Sequence
from multiprocessing import forkserver
from typing import Any

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnvWrapper, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn

from corner_env import Role, SingleAgentEnv, check_role, other_role
from corner_env.batched import BatchedGame
from corner_env.geometry import reflect_across_bisector
from corner_env.pymunk_games import GameBatch, PymunkGames
from corner_env.vector_sb3 import RoleVecEnv
from training.args import GameArgs, VecEnvKind
from training.layers.game_randomisation import DrawnGames, GameDraw
from training.layers.starts import BatchedWinnableStarts, HardStarts, WinnableStarts
from training.layers.wrappers import (
    CanonicalFrame,
    HeadingActions,
    ValueShaping,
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


def make_env_factory(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    seed: int,
    *,
    heading_actions: bool,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
    heading_bound: float = 1.0,
) -> Callable[[], gymnasium.Env]:
    """A picklable factory of one monitored training env (rank given by `seed`); with
    `shaping_gamma`, its rewards are shaped by `ValueShaping` (Monitor records the unshaped);
    heading actions come from `heading_space(heading_bound)`."""
    parent = os.getpid()

    def factory() -> gymnasium.Env:
        if os.getpid() != parent:
            # A SubprocVecEnv worker: Ctrl-C is for the trainer, which saves a checkpoint and
            # then closes the workers; and one torch thread each, the machine has few cores.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            torch.set_num_threads(1)
        config = game.config()
        pool = OpponentPool(opponents, other_role(role), config, seed)
        env: gymnasium.Env = SingleAgentEnv(role, pool, config=config)
        rule = game.start_rule()
        if rule is not None:
            env = WinnableStarts(env, rule)
        if canonical_frame:
            env = CanonicalFrame(env)
        if heading_actions:
            env = HeadingActions(env, heading_bound)
        env = Monitor(env)
        if shaping_gamma is not None:
            env = ValueShaping(env, role, shaping_gamma)
        return env

    return factory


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
    """`n_envs` games of the single-agent game for `role`, as one SB3 VecEnv.

    "pymunk" (or its old name "dummy") plays them in a pymunk env each, "batched" in the batched
    engine: the same layers over `RoleVecEnv` either way (`make_role_vec_env`), so the two give
    the same games. "subproc" runs a pymunk env per process, each in the Gymnasium wrappers
    (`make_env_factory`, with `game_draw` `DrawnGames`); see benchmarks/bench_training.py for
    which is faster. A `hard_start_share` (the curriculum `training.layers.starts.HardStarts`)
    needs "pymunk" or "batched".
    """
    if n_envs < 1:
        raise ValueError(f"n_envs must be a whole number >= 1, got {n_envs}")
    if vec_env not in (*ENGINES, "subproc"):
        raise ValueError(
            f"vec_env must be 'pymunk', 'batched', 'subproc' or 'dummy' (pymunk's old name), "
            f"got {vec_env!r}"
        )
    if game_draw is not None and vec_env == "batched":
        raise ValueError(
            "vec_env 'batched' does not draw games yet: pass --vec-env pymunk (with the pymunk "
            "env's PPO settings: --n-envs 4 --preset pymunk_ppo)"
        )
    if vec_env in ENGINES and game_draw is None:
        return make_role_vec_env(
            role,
            opponents,
            game,
            n_games=n_envs,
            seed=seed,
            engine=ENGINES[vec_env],
            heading_actions=heading_actions,
            canonical_frame=canonical_frame,
            shaping_gamma=shaping_gamma,
            hard_start_share=hard_start_share,
            heading_bound=heading_bound,
        )
    if hard_start_share:
        raise ValueError(
            "hard_start_share replays starts in the vector envs over a game batch only: give "
            "--vec-env pymunk or batched, and no game draw (or a share of 0)"
        )
    make_factory: Callable[..., Callable[[], gymnasium.Env]] = make_env_factory
    if game_draw is not None:
        make_factory = functools.partial(drawn_games_factory, game_draw)
    factories = [
        make_factory(
            role,
            opponents,
            game,
            seed + rank,
            heading_actions=heading_actions,
            canonical_frame=canonical_frame,
            shaping_gamma=shaping_gamma,
            heading_bound=heading_bound,
        )
        for rank in range(n_envs)
    ]
    if vec_env == "subproc":
        _start_forkserver_deaf_to_ctrl_c()
        venv: Any = SubprocVecEnv(factories, start_method="forkserver")
    else:
        venv = DummyVecEnv(factories)
    venv.seed(seed)
    return venv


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
    hard_start_share: float = 0.0,
    heading_bound: float = 1.0,
) -> Any:
    """`n_games` games for `role` in `engine`'s batch (`BatchedGame`, or `PymunkGames` for a
    pymunk env per game), as one SB3 VecEnv: `RoleVecEnv` and the training layers over it.

    Game g has its opponent pool (`batched_pool`), its winnable starts (`BatchedWinnableStarts`)
    and their generators seeded seed + g, then the canonical frame, heading actions,
    `VecMonitor` (unshaped returns) and value shaping in that order. A `hard_start_share`
    replays that share of the starts from the hardest ones (`HardStarts`, which needs winnable
    starts).
    """
    config = game.config()
    opponent = batched_pool(opponents, other_role(role), config, n_games, seed)
    rule = game.start_rule()
    starts: Any = None if rule is None else BatchedWinnableStarts(config, n_games, rule, seed=seed)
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
    its action is reflected back, game by game; the observation space widened as there."""

    def __init__(self, venv: VecEnv) -> None:
        self.corner_angle = venv.unwrapped.config.corner_angle
        space = venv.observation_space
        low, high = space.low.copy(), space.high.copy()
        low[:8], high[:8] = -math.sqrt(2.0), math.sqrt(2.0)
        super().__init__(venv, gymnasium.spaces.Box(low, high, dtype=np.float32))
        self._mirrored = np.zeros(self.num_envs, dtype=bool)

    def reset(self) -> np.ndarray:
        observations, self._mirrored = to_canonical(self.venv.reset(), self.corner_angle)
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        mirrored = self._mirrored
        if mirrored.any():
            # As CanonicalFrame: a reflected action is float32, the others go on as they came.
            actions = np.array(actions)
            back = reflect_across_bisector(actions[mirrored], self.corner_angle)
            actions[mirrored] = back.astype(np.float32)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        observations, self._mirrored = to_canonical(observations, self.corner_angle)
        for game in np.flatnonzero(dones):
            final, _ = to_canonical(infos[game]["terminal_observation"], self.corner_angle)
            infos[game] = {**infos[game], "terminal_observation": final}
        return observations, rewards, dones, infos


class VecValueShaping(VecEnvWrapper):
    """`ValueShaping` in every game of the batched engine's VecEnv (a `RoleVecEnv` at its core,
    under layers that leave its rewards as they are): F = gamma V(s') - V(s) per game, added to
    the pursuer's reward or taken from the evader's.

    V (`value_potentials`) comes from one `game_values` call on every game per step, read from
    the engine's state; a game that ended has V = 0 (terminated, or at the horizon where the cap
    H - t is 0) and goes on from the potential of its new start. The shaped rewards are the
    engine's float64 rewards plus F, rounded to float32 once, as DummyVecEnv rounds a single
    env's. `shaping` holds the last step's terms as added (float64, one per game).
    """

    def __init__(self, venv: VecEnv, role: Role, gamma: float) -> None:
        super().__init__(venv)
        engine = venv.unwrapped
        if not isinstance(engine, RoleVecEnv):
            raise TypeError(
                f"VecValueShaping needs the batched engine's RoleVecEnv inside, got {engine!r}"
            )
        self.engine = engine
        self.sign = 1.0 if check_role(role) == "pursuer" else -1.0
        self.gamma = gamma
        self.config = engine.config
        self._potential = np.zeros(self.num_envs)
        self.shaping = np.zeros(self.num_envs)

    def _potentials_now(self) -> np.ndarray:
        games = self.engine.games
        times = games.steps * self.config.dt
        return value_potentials(games.pursuer, games.evader, games.los, times, self.config)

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


def drawn_games_factory(
    game_draw: GameDraw,
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    seed: int,
    **stack: Any,
) -> Callable[[], gymnasium.Env]:
    """A picklable factory of `DrawnGames` around `training.layers.vec_envs.make_env_factory`'s
    training env (`stack`: its keyword arguments), with `game` (a GameArgs: the base game and start
    rule) and `seed`, the rank's seed, as make_env_factory takes them. ValueError for an opponent
    that is a model trained on the game's parameters: pools feed their models the env's 10
    numbers."""
    for spec in opponents:
        if spec_sees_game(spec):
            raise ValueError(
                f"opponent {spec!r} was trained on the game's parameters, which training's "
                f"opponent pools do not feed it yet: give opponents trained without them"
            )

    def build(drawn: GameArgs, opponent_seed: int) -> gymnasium.Env:
        return make_env_factory(role, opponents, drawn, opponent_seed, **stack)()

    def factory() -> gymnasium.Env:
        return DrawnGames(build, game, game_draw)

    return factory
