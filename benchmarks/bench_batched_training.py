"""PPO training speed with the training scripts' full defaults: the pymunk env against the batched
engine, side by side.

    python -m benchmarks.bench_batched_training [--steps 16384] [--rounds 2] [--sizes 64 256]
        [--env-seconds 10]

The evader learns against the open-loop analytic pursuer with everything `train_evader` turns on
by default: winnable starts (t_f* >= 1 s, margin 2 steps), value shaping, heading actions and
corner features. Cases: `make_vec_env`'s pymunk env x 4 (`--vec-env pymunk`, the same layers as
the engine's) with the pymunk env's PPO settings, the batched engine with 4 games and the same
settings, and the batched engine with each
of `--sizes` games, 32 steps per rollout and minibatches of 2048. Each case learns a rollout to
warm up, then `--steps` steps (rounded up to whole rollouts) per round; the rounds interleave the
cases, so that a change in the machine's load touches them alike. Then the vec envs alone, random
actions, for `--env-seconds` each. Rates are per wall-clock second and per second of this
process's CPU time (one torch thread: what one core does however busy the machine is); the ratio
is taken on the second.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from typing import Any

import numpy as np

from training.args import AlgoArgs, GameArgs
from training.layers.vec_envs import make_vec_env

BATCHED_PPO = {"n_steps": 32, "batch_size": 2048}  # PPO settings for many games per step


def default_vec_env(kind: str, n_envs: int, gamma: float) -> Any:
    """The evader's training env as `train_evader` builds it by default, on `kind`."""
    return make_vec_env(
        "evader", ["analytic"], GameArgs(), n_envs=n_envs, seed=0, vec_env=kind,
        heading_actions=True, shaping_gamma=gamma,
    )  # fmt: skip


def cases(sizes: list[int]) -> dict[str, tuple[str, int, AlgoArgs]]:
    table = {
        "pymunk x 4, n_steps 512, batch 256": ("pymunk", 4, AlgoArgs(preset="pymunk_ppo")),
        "batched, 4 games, the same PPO settings": ("batched", 4, AlgoArgs(preset="pymunk_ppo")),
    }
    for n in sizes:
        table[f"batched, {n} games, n_steps 32, batch 2048"] = (
            "batched",
            n,
            AlgoArgs(**BATCHED_PPO),
        )
    return table


def learn_rates(model: Any, steps: int) -> tuple[float, float]:
    """PPO steps per wall-clock and per CPU second over `steps` steps, whole rollouts."""
    rollout = model.n_steps * model.n_envs
    steps = -(-steps // rollout) * rollout
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def env_rates(kind: str, n_envs: int, seconds: float) -> tuple[float, float]:
    """Game steps per wall-clock and per CPU second of the env alone, random actions."""
    env = default_vec_env(kind, n_envs, AlgoArgs().gamma)
    env.reset()
    rng = np.random.default_rng(0)
    steps = 0
    wall, cpu = time.perf_counter(), time.process_time()
    while time.perf_counter() - wall < seconds:
        env.step(rng.uniform(-1.0, 1.0, (n_envs, 2)).astype(np.float32))
        steps += n_envs
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--steps", type=int, default=16_384, help="timed PPO steps per case, >= 1 (default 16384)"
    )
    parser.add_argument(
        "--rounds", type=int, default=2, help="interleaved rounds, >= 1 (default 2)"
    )
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=[64, 256], help="games of the batched cases, >= 1"
    )
    parser.add_argument(
        "--env-seconds", type=float, default=10.0, help="seconds per env-alone row, >= 0 (0: none)"
    )
    args = parser.parse_args(argv)
    for name, value in (("--steps", args.steps), ("--rounds", args.rounds)):
        if value < 1:
            parser.error(f"{name} must be a whole number >= 1, got {value}")
    if min(args.sizes) < 1:
        parser.error(f"--sizes must be whole numbers >= 1, got {args.sizes}")
    if not 0 <= args.env_seconds < math.inf:  # also rejects nan
        parser.error(f"--env-seconds must be a finite number >= 0, got {args.env_seconds}")
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    print(f"cores: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}", flush=True)
    models = {}
    for name, (kind, n, algo) in cases(args.sizes).items():
        model = algo.build(default_vec_env(kind, n, algo.gamma), 0, None)
        model.learn(algo.n_steps * n)  # warm-up: the first rollout and update
        models[name] = model
    rates: dict[str, list[tuple[float, float]]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            rates[name].append(learn_rates(model, args.steps))
    print(f"load average after: {os.getloadavg()[0]:.2f}\n")
    print("| PPO, evader vs open-loop analytic pursuer, full defaults | steps/s | per CPU second "
          "| x pymunk x 4 (CPU) |")  # fmt: skip
    print("|---|---|---|---|")
    base = float(np.mean([cpu for _, cpu in rates[next(iter(rates))]]))
    for name, measured in rates.items():
        wall, cpu = np.mean(measured, axis=0)
        print(f"| {name} | {wall:,.0f} | {cpu:,.0f} | {cpu / base:.1f} |")
    if args.env_seconds:
        print("\n| env alone, random actions | game steps/s | per CPU second |\n|---|---|---|")
        for kind, n in [("pymunk", 4), *(("batched", size) for size in args.sizes)]:
            wall, cpu = env_rates(kind, n, args.env_seconds)
            print(f"| {kind}, {n} games | {wall:,.0f} | {cpu:,.0f} |", flush=True)


if __name__ == "__main__":
    main()
