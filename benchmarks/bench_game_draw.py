"""What drawing every episode's game costs: PPO training steps per second with and without it.

    python -m benchmarks.bench_game_draw [--steps 20000] [--rounds 3] [--shaping off on]

With a game draw (`--corner-angle-range 0.5 2.5 --evader-speed-range 0.3 1.3`, the `angles` and
`speeds` suites' ranges) every game draws its game at each start, its winnable start in it
(`training.layers.game_randomisation.DrawnGameStarts`) and an analytic pursuer made for it
(`training.layers.vec_envs.DrawnGameOpponents`, one Python call per game and step where the one
game has the batched analytic pursuer), and the game's parameters follow every observation. This
times train_evader's workload (PPO, the pymunk env x 4, heading actions, winnable starts, the
open-loop analytic pursuer, evaluation off) both ways, alternating in one run so that the
machine's load falls on both alike, and prints steps per CPU second and the ratio."""

from __future__ import annotations

import argparse
import time

from training.args import AlgoArgs, GameArgs
from training.layers.game_randomisation import GameDraw
from training.layers.vec_envs import make_vec_env

DRAW = GameDraw(corner_angle=(0.5, 2.5), evader_speed=(0.3, 1.3))


def measure(draw: GameDraw | None, steps: int, shaping: bool, seed: int = 0) -> float:
    """PPO training steps per CPU second of this process, with or without `draw`."""
    import torch

    torch.set_num_threads(1)
    env = make_vec_env(
        "evader", ["analytic"], GameArgs(), n_envs=4, seed=seed, heading_actions=True,
        shaping_gamma=0.99 if shaping else None, game_draw=draw,
    )  # fmt: skip
    try:
        model = AlgoArgs(preset="pymunk_ppo").build(env, seed, None)
        model.learn(2048)  # warm-up: the first rollout, torch's first update
        start, before = time.process_time(), model.num_timesteps
        model.learn(steps, reset_num_timesteps=False)
        # The steps PPO took, whole rollouts: more than `steps` where they are not a multiple.
        return (model.num_timesteps - before) / (time.process_time() - start)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--steps", type=int, default=20_000, help="timed PPO steps, >= 1 (default 20000)"
    )
    parser.add_argument(
        "--rounds", type=int, default=3, help="alternations of the two, >= 1 (default 3)"
    )
    parser.add_argument(
        "--shaping",
        nargs="+",
        choices=["off", "on"],
        default=["off", "on"],
        help="without and/or with the value shaping (default: both)",
    )
    args = parser.parse_args(argv)
    for name, value in (("--steps", args.steps), ("--rounds", args.rounds)):
        if value < 1:
            parser.error(f"{name} must be a whole number >= 1, got {value}")
    for shaping in args.shaping:
        one, drawn = [], []
        for _ in range(args.rounds):
            one.append(measure(None, args.steps, shaping == "on"))
            drawn.append(measure(DRAW, args.steps, shaping == "on"))
        best_one, best_drawn = max(one), max(drawn)
        print(
            f"value shaping {shaping}: one game {best_one:,.0f} steps per CPU second, drawn "
            f"games {best_drawn:,.0f} (x {best_drawn / best_one:.2f}; best of {args.rounds})"
        )


if __name__ == "__main__":
    main()
