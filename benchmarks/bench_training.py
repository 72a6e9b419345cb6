"""Which vectorised env trains faster here: DummyVecEnv (one process) or SubprocVecEnv?

    python -m benchmarks.bench_training [--steps 20000] [--n-envs 2 4] [--vec-env dummy subproc]
        [--shaping off on]

For each (vec env, n_envs), without and with the value shaping (by default), it times PPO
learning `steps` environment steps against the open-loop analytic pursuer on winnable starts (the
workload of train_evader, evaluation off), after a short warm-up that pays for process start-up,
and prints steps per second. Run it on an idle machine: other jobs on the same cores skew the
comparison.
"""

from __future__ import annotations

import argparse
import os
import time

from training.args import AlgoArgs, GameArgs
from training.layers.vec_envs import make_vec_env


def measure(vec_env: str, n_envs: int, steps: int, shaping: bool, seed: int = 0) -> float:
    """PPO training steps per second with this vec env (`shaping`: with `VecValueShaping`, which
    plans once per step in the env)."""
    import torch

    torch.set_num_threads(1)
    game = GameArgs(winnable_starts=True)
    env = make_vec_env(
        "evader", ["analytic"], game, n_envs=n_envs, seed=seed, vec_env=vec_env,
        heading_actions=True, shaping_gamma=0.99 if shaping else None,
    )  # fmt: skip
    try:
        model = AlgoArgs(n_steps=max(256, 2048 // n_envs), batch_size=256).build(env, seed, None)
        model.learn(2048)  # warm-up: worker start, first rollout
        start, before = time.perf_counter(), model.num_timesteps
        model.learn(steps, reset_num_timesteps=False)
        # The steps PPO took, whole rollouts: more than `steps` where they are not a multiple.
        return (model.num_timesteps - before) / (time.perf_counter() - start)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--steps", type=int, default=20_000, help="timed steps, >= 2048 (default: 20000)"
    )
    parser.add_argument(
        "--n-envs", type=int, nargs="+", default=[2, 4], help="env counts, >= 1 (default: 2 4)"
    )
    parser.add_argument(
        "--vec-env",
        nargs="+",
        choices=("dummy", "subproc"),
        default=["dummy", "subproc"],
        help="vectorised envs to compare (default: both)",
    )
    parser.add_argument(
        "--shaping",
        nargs="+",
        choices=("off", "on"),
        default=["off", "on"],
        help="without and/or with the value shaping (default: both)",
    )
    args = parser.parse_args(argv)
    if args.steps < 2048:
        parser.error(f"--steps must be a whole number >= 2048, got {args.steps}")
    if min(args.n_envs) < 1:
        parser.error(f"--n-envs must be whole numbers >= 1, got {args.n_envs}")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    print(f"cores: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}")
    for shaping in (choice == "on" for choice in args.shaping):
        for n in args.n_envs:
            for kind in args.vec_env:
                rate = measure(kind, n, args.steps, shaping)
                print(
                    f"shaping={shaping!s:5s} {kind:8s} n_envs={n}: {rate:7.0f} steps/s", flush=True
                )


if __name__ == "__main__":
    main()
