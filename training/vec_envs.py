"""Vectorised training envs: SB3's DummyVecEnv or SubprocVecEnv over the pymunk env, or the batched
engine (`--vec-env`)."""

from __future__ import annotations

import functools
import os
import signal
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium

from corner_env import Role, SingleAgentEnv, other_role
from training.args import GameArgs, VecEnvKind
from training.game_draw import GameDraw, drawn_games_factory
from training.players import OpponentPool, batched_player
from training.starts import WinnableStarts
from training.wrappers import CanonicalFrame, HeadingActions, ValueShaping


def make_env_factory(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    seed: int,
    *,
    heading_actions: bool,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
) -> Callable[[], gymnasium.Env]:
    """A picklable factory of one monitored training env (rank given by `seed`); with
    `shaping_gamma`, its rewards are shaped by `ValueShaping` (Monitor records the unshaped)."""
    parent = os.getpid()

    def factory() -> gymnasium.Env:
        from stable_baselines3.common.monitor import Monitor

        if os.getpid() != parent:
            # A SubprocVecEnv worker: Ctrl-C is for the trainer, which saves a checkpoint and
            # then closes the workers; and one torch thread each, the machine has few cores.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            import torch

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
            env = HeadingActions(env)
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
    import threading
    from multiprocessing import forkserver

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
    vec_env: VecEnvKind = "dummy",
    heading_actions: bool = False,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
    game_draw: GameDraw | None = None,
) -> Any:
    """`n_envs` copies of the single-agent game for `role`, seeded seed, seed + 1, ...

    Each copy has its own opponent pool (seeded like the copy). `vec_env` is "dummy" (all in this
    process) or "subproc" (one process each); see benchmarks/bench_training.py for which is faster.
    "batched" plays the n_envs games in the batched engine instead (`make_batched_vec_env`).
    With `game_draw`, each copy draws every episode's game (`training.game_draw.DrawnGames`).
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if n_envs < 1:
        raise ValueError(f"n_envs must be a whole number >= 1, got {n_envs}")
    if vec_env == "batched":
        if game_draw is not None:
            raise ValueError("vec_env 'batched' does not draw games yet: pass --vec-env dummy")
        return make_batched_vec_env(
            role,
            opponents,
            game,
            n_games=n_envs,
            seed=seed,
            heading_actions=heading_actions,
            canonical_frame=canonical_frame,
            shaping_gamma=shaping_gamma,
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
        )
        for rank in range(n_envs)
    ]
    if vec_env == "subproc":
        _start_forkserver_deaf_to_ctrl_c()
        venv = SubprocVecEnv(factories, start_method="forkserver")
    elif vec_env == "dummy":
        venv = DummyVecEnv(factories)
    else:
        raise ValueError(f"vec_env must be 'dummy', 'subproc' or 'batched', got {vec_env!r}")
    venv.seed(seed)
    return venv


def make_batched_vec_env(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    *,
    n_games: int,
    seed: int,
    heading_actions: bool = False,
    canonical_frame: bool = False,
    shaping_gamma: float | None = None,
) -> Any:
    """`n_games` games for `role` in the batched engine, as one SB3 VecEnv (`RoleVecEnv` under
    `VecMonitor`), against one opponent spec. What it cannot do yet raises ValueError naming the
    option to turn off: opponent pools, winnable starts, the canonical frame, value shaping."""
    from stable_baselines3.common.vec_env import VecMonitor

    from corner_env.vector_sb3 import RoleVecEnv, VecHeadingActions

    missing = [
        (len(opponents) != 1, f"a pool of opponents ({list(opponents)}): give one"),
        (game.start_rule() is not None, "winnable starts: pass --no-winnable-starts"),
        (canonical_frame, "the canonical frame: pass --no-canonical-frame"),
        (shaping_gamma is not None, "value shaping: pass --no-value-shaping"),
    ]
    for lacking, what in missing:
        if lacking:
            raise ValueError(f"vec_env 'batched' does not do {what}")
    config = game.config()
    opponent = batched_player(opponents[0], other_role(role), config, n_games, seed)
    venv: Any = RoleVecEnv(role, opponent, n_games=n_games, config=config, seed=seed)
    if heading_actions:
        venv = VecHeadingActions(venv)
    return VecMonitor(venv)
