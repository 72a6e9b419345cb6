"""The batched engine's speed beside the pymunk env's, MPE2's and VMAS's, and PPO's training speed
on it.

    python -m benchmarks.bench_batched [--seconds 3] [--sizes 1 64 1024 4096] [--ppo-steps 20000]

Everything is measured in one run, one after the other on the same machine, each on one thread,
per wall-clock second and per second of the process's CPU time: where other jobs share the cores
the first drops and the second much less, and the ratios (taken per CPU second) hold.

Game steps per second (random actions, games restarted as they end, observations included):
- the pymunk env through its parallel API, and MPE2's simple_tag (continuous actions), one
  game per step (`benchmarks/bench_env.py`'s measure), simple_tag both as its default (three
  adversaries, one good agent, two obstacles) and 1v1 without obstacles;
- VMAS's simple_tag 1v1 without landmarks (torch on the CPU, one thread, its 10 physics substeps
  per step) at each of `--sizes` games per step, every game restarted at simple_tag's horizon of
  25 steps (MPE's max_cycles; VMAS ends no game earlier); skipped, with a note, where the `bench`
  extra (vmas) is not installed;
- the batched engine (`corner_env.batched.BatchedGame`) at each of `--sizes` games per step;
- the evader's Gymnasium vector env (`RoleVectorEnv`) at the same sizes with the batched
  open-loop analytic pursuer as the opponent, which plans once per game start (in Python: most
  of these rows' time);
- the pursuer's vector env against the batched random evader, an opponent of next to no cost:
  the engine with an opponent, observations and autoreset, random actions.
The last column is each row's rate over VMAS's at the same number of games, per CPU second.

PPO training steps per second (`--ppo-steps` timed steps after a warm-up), the evader against the
open-loop analytic pursuer, the network and PPO settings of `training.args.AlgoArgs`:
- the pymunk env's DummyVecEnv x 4 (`make_vec_env`, preset `pymunk_ppo`) with winnable starts,
  heading actions and value shaping (a plan per step), as `train_evader --vec-env dummy` runs;
- the same without shaping and winnable starts (the env's own start distribution);
- the batched SB3 VecEnv (`RoleVecEnv`) with 4 games and the same PPO settings;
- the batched SB3 VecEnv with 256 games, 32 steps per rollout and minibatches of 2048.
`--ppo-steps 0` skips this part.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from benchmarks.bench_env import check_seconds, require_mpe2, steps_per_second
from corner_env import GameConfig, parallel_env
from corner_env.batched import BatchedGame, numba_enabled
from corner_env.vector import RoleVectorEnv
from policies.batched_players import BatchedDominantPursuer, BatchedRandomEvader

ACTION_BANK = 64  # pre-drawn action arrays per size, cycled through
VMAS_HORIZON = 25  # steps per VMAS game: MPE simple_tag's max_cycles, which VMAS's port keeps


class Rates(NamedTuple):
    """Steps per wall-clock second, and per second of this process's CPU time (what one core
    does however busy the machine is; every measure here runs on one thread)."""

    wall: float
    cpu: float


def _timed(step: Callable[[int], None], games_per_call: int, seconds: float) -> Rates:
    """Call step(k) for k = 0, 1, ... for at least `seconds`; game steps per second and per CPU
    second."""
    step(0)  # warm-up: numba's first call loads the compiled kernel
    calls = 0
    start, cpu_start = time.perf_counter(), time.process_time()
    while True:
        step(calls)
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            cpu = time.process_time() - cpu_start
            return Rates(calls * games_per_call / elapsed, calls * games_per_call / cpu)


def _timed_call(measure: Callable[[], float]) -> Rates:
    """`measure()`'s rate per second, and per CPU second (scaled by wall time over CPU time)."""
    start, cpu_start = time.perf_counter(), time.process_time()
    rate = measure()
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    return Rates(rate, rate * wall / cpu)


def engine_rate(n_games: int, seconds: float) -> Rates:
    """Game steps per second of BatchedGame alone, both roles random."""
    games = BatchedGame(n_games, GameConfig(), seed=0)
    games.reset()
    rng = np.random.default_rng(0)
    bank = rng.uniform(-1.0, 1.0, (ACTION_BANK, 2, n_games, 2)).astype(np.float32)

    def step(k: int) -> None:
        ended = ~games.running
        if ended.any():
            games.reset(ended)
        games.step(*bank[k % ACTION_BANK])

    return _timed(step, n_games, seconds)


# The learner's role in RoleVectorEnv's rows: (the rows' label, the batched opponent).
VECTOR_CASES = {
    "evader": ("RoleVectorEnv, evader vs analytic pursuer", BatchedDominantPursuer),
    "pursuer": ("RoleVectorEnv, pursuer vs random evader", BatchedRandomEvader),
}


def vector_rate(role: str, n_games: int, seconds: float) -> Rates:
    """Game steps per second of `role`'s vector env against its opponent in VECTOR_CASES."""
    config = GameConfig()
    opponent = VECTOR_CASES[role][1](config, n_games)
    envs = RoleVectorEnv(role, opponent, n_games=n_games, config=config, seed=0)
    envs.reset()
    rng = np.random.default_rng(0)
    bank = rng.uniform(-1.0, 1.0, (ACTION_BANK, n_games, 2)).astype(np.float32)
    return _timed(lambda k: envs.step(bank[k % ACTION_BANK]), n_games, seconds)


def vmas_simple_tag(n_games: int) -> Any:
    """VMAS's simple_tag 1v1 (one adversary, one good agent, no landmarks), `n_games` games on
    torch's CPU backend, continuous actions, games ending at VMAS_HORIZON; seeded, not reset."""
    import vmas

    return vmas.make_env(
        "simple_tag", num_envs=n_games, device="cpu", continuous_actions=True,
        max_steps=VMAS_HORIZON, seed=0, num_adversaries=1, num_good_agents=1, num_landmarks=0,
    )  # fmt: skip


def vmas_rate(n_games: int, seconds: float) -> Rates:
    """Game steps per second of `vmas_simple_tag`, one thread, both agents random."""
    import torch

    torch.set_num_threads(1)
    env = vmas_simple_tag(n_games)
    env.reset()
    generator = torch.Generator().manual_seed(0)
    # Both agents' actions uniform in VMAS's range for them, [-1, 1] (u_range 1).
    draws = torch.rand((ACTION_BANK, len(env.agents), n_games, 2), generator=generator) * 2 - 1
    bank = [list(joint.unbind()) for joint in draws]

    def step(k: int) -> None:
        _, _, dones, _ = env.step(bank[k % ACTION_BANK])
        if dones.any():  # all at once: every game started together and simple_tag ends none early
            env.reset()

    return _timed(step, n_games, seconds)


def ppo_rate(case: str, steps: int, seed: int = 0) -> Rates:
    """PPO training steps per second for one of the cases in the module docstring."""
    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from corner_env.vector_sb3 import RoleVecEnv
    from training.args import AlgoArgs, GameArgs
    from training.layers.vec_envs import make_vec_env

    torch.set_num_threads(1)
    algo = AlgoArgs(preset="pymunk_ppo")
    if case == "dummy_default":
        env = make_vec_env(
            "evader", ["analytic"], GameArgs(winnable_starts=True), n_envs=4, seed=seed,
            heading_actions=True, shaping_gamma=algo.gamma,
        )  # fmt: skip
    elif case == "dummy_plain":
        env = make_vec_env(
            "evader", ["analytic"], GameArgs(winnable_starts=False), n_envs=4, seed=seed
        )
    else:
        n_games = 4 if case == "batched_4" else 256
        config = GameConfig()
        env = VecMonitor(
            RoleVecEnv(
                "evader",
                BatchedDominantPursuer(config, n_games),
                n_games=n_games,
                config=config,
                seed=seed,
            )
        )
        if case == "batched_256":
            algo = AlgoArgs(n_steps=32, batch_size=2048)
    model = algo.build(env, seed, None)
    warm_up = algo.n_steps * env.num_envs
    model.learn(warm_up)
    return _timed_call(lambda: _learn_rate(model, steps))


def _learn_rate(model: Any, steps: int) -> float:
    start, before = time.perf_counter(), model.num_timesteps
    model.learn(steps, reset_num_timesteps=False)
    # The steps PPO took, whole rollouts: more than `steps` where they are not a multiple.
    return (model.num_timesteps - before) / (time.perf_counter() - start)


PPO_CASES = {
    "dummy_default": "DummyVecEnv x 4, winnable starts, shaping (n_steps 512, batch 256)",
    "dummy_plain": "DummyVecEnv x 4, unshaped, env's starts",
    "batched_4": "batched RoleVecEnv, 4 games, same PPO settings, unshaped",
    "batched_256": "batched RoleVecEnv, 256 games, n_steps 32, batch 2048, unshaped",
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="least time per measure, > 0")
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096], help="games per step, >= 1"
    )
    parser.add_argument(
        "--ppo-steps", type=int, default=20_000, help="timed PPO steps per case, >= 0 (0: skip)"
    )
    args = parser.parse_args(argv)
    check_seconds(parser, "--seconds", args.seconds)
    if min(args.sizes) < 1:
        parser.error(f"--sizes must be whole numbers >= 1, got {args.sizes}")
    if args.ppo_steps < 0:
        parser.error(f"--ppo-steps must be a whole number >= 0, got {args.ppo_steps}")
    require_mpe2("benchmarks.bench_batched")
    from mpe2 import simple_tag_v4

    print(f"numba: {'on' if numba_enabled() else 'off (plain Python kernel)'}")
    pymunk = _timed_call(lambda: steps_per_second(parallel_env, -1.0, args.seconds))
    mpe = _timed_call(
        lambda: steps_per_second(
            lambda: simple_tag_v4.parallel_env(continuous_actions=True), 0.0, args.seconds
        )
    )
    mpe_1v1 = _timed_call(
        lambda: steps_per_second(
            lambda: simple_tag_v4.parallel_env(
                continuous_actions=True, num_adversaries=1, num_obstacles=0
            ),
            0.0,
            args.seconds,
        )
    )
    rows = [
        ("pymunk env (parallel API)", 1, pymunk),
        ("MPE2 simple_tag, default (3 adversaries, 2 obstacles)", 1, mpe),
        ("MPE2 simple_tag 1v1, no obstacles", 1, mpe_1v1),
    ]
    try:
        import vmas  # noqa: F401  (the bench extra)
    except ImportError:
        vmas_rates = {}
        print('VMAS: not installed, its rows skipped (from the clone: pip install -e ".[bench]")')
    else:
        vmas_rates = {n: vmas_rate(n, args.seconds) for n in args.sizes}
    rows += [("VMAS simple_tag 1v1, no landmarks", n, vmas_rates[n]) for n in vmas_rates]
    engine = "BatchedGame"
    rows += [(engine, n, engine_rate(n, args.seconds)) for n in args.sizes]
    for role, (label, _) in VECTOR_CASES.items():
        rows += [(label, n, vector_rate(role, n, args.seconds)) for n in args.sizes]
    print(
        "| env | games per step | game steps/s | per CPU second | x pymunk env (CPU)"
        " | x VMAS (CPU) |"
    )
    print("|---|---|---|---|---|---|")
    for name, n, rates in rows:
        ratio = rates.cpu / pymunk.cpu
        # The rows VMAS is the yardstick of, size for size.
        batched = name == engine or name.startswith("RoleVectorEnv")
        versus_vmas = f"{rates.cpu / vmas_rates[n].cpu:.2f}" if batched and n in vmas_rates else ""
        print(
            f"| {name} | {n} | {rates.wall:,.0f} | {rates.cpu:,.0f} | {ratio:.2f} | {versus_vmas} |"
        )
    if args.ppo_steps:
        print()
        print(
            "| PPO, evader vs open-loop analytic pursuer | steps/s | per CPU second "
            "| x DummyVecEnv |"
        )
        print("|---|---|---|---|")
        base = None
        for case, label in PPO_CASES.items():
            rates = ppo_rate(case, args.ppo_steps)
            base = base or rates
            ratio = rates.cpu / base.cpu
            print(f"| {label} | {rates.wall:,.0f} | {rates.cpu:,.0f} | {ratio:.1f} |")


if __name__ == "__main__":
    main()
