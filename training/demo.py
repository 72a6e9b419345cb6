"""The main job: the analytic dominant pursuer against the scripted evaders, with a report folder.

    python -m training.demo [--episodes 40] [--seed 0] [--out reports/demo] [--train-steps 300000]

Plays seeded random starts of the default game (the env's own, `reset(seed=seed + k)`), each against
the plan-aware, shadow-seeking and random evaders, and writes `summary.json` (the JSON of
`training.evaluation.evaluate`: per episode start, evader, outcome, tracking time, the planner's
t_f*, word and ratio; in aggregate each role's measures), `partition.png` (the paper's Fig. 11 for
one evader start) and `episode.png` (a rendered episode against the plan-aware evader). Against the
open-loop dominant pursuer no evader can break sight before t_f*, so every ratio is at least 1 up to
a step of discretisation, and the plan-aware evader's ratio shows how tight t_f* is.

Then it trains a small PPO evader against the open-loop pursuer (`--train-steps`, 0 to skip) on
starts the evader can win (`--winnable-starts` of the training scripts), evaluates it against the
plan-aware evader on fresh starts of that kind, and adds `learned_evader.json` (the evaluation of
`training.evaluation.evaluate`), `learning_curve.png` (its ratio to t_f* over training) and
`learned_trajectories.png` (its episodes over the partition map); its training run's folder is
`runs/` inside the output folder (`reports/demo/runs/demo_evader__<seed>__<UTC time>/`).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

import numpy as np
import torch

from corner_env import GameConfig, raw_env
from corner_env.render import render_frame, zoom_view
from policies.partition import compute_partition, draw_partition
from training.args import AlgoArgs, GameArgs, LayerArgs, RunArgs
from training.evaluation.evaluate import (
    draw_starts,
    evaluate,
    play_episode,
    print_report,
    to_json,
    write_json,
)
from training.players.registry import make_player

# Steps of the demo's evader training, on the batched engine: enough for an evader that escapes
# from most starts, few enough for the main job to take a minute or two (the results page says
# how long it took).
DEMO_TRAIN_STEPS = 300_000
DEMO_EVAL_EPISODES = 50  # starts the learned evader is evaluated on

EVADERS = ("plan_aware", "shadow_seeking", "random")  # the scripted evaders the demo plays


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m training.demo",
        description=__doc__,
        formatter_class=argparse.RawTextHelpFormatter,
    )
    parser.add_argument(
        "--episodes", type=int, default=40, help="random starts, >= 1 (default: 40)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the first start, >= 0 (default: 0)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("reports/demo"),
        help="output folder; the training run goes to its runs/ (default: reports/demo)",
    )
    parser.add_argument(
        "--learned-episodes",
        type=int,
        default=DEMO_EVAL_EPISODES,
        help=f"starts the learned evader is evaluated on, >= 1 (default: {DEMO_EVAL_EPISODES})",
    )
    parser.add_argument(
        "--train-steps",
        type=int,
        default=DEMO_TRAIN_STEPS,
        help=f"steps of the learned evader's training, >= 0, 0 skips it "
        f"(default: {DEMO_TRAIN_STEPS})",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be a whole number >= 1, got {args.episodes}")
    if args.seed < 0:
        parser.error(f"--seed must be a whole number >= 0, got {args.seed}")
    if args.learned_episodes < 1:
        parser.error(f"--learned-episodes must be a whole number >= 1, got {args.learned_episodes}")
    if args.train_steps < 0:
        parser.error(f"--train-steps must be a whole number >= 0, got {args.train_steps}")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    # One torch thread: torch's own threads fight the env for two cores, many times slower.
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    config = GameConfig()
    starts = draw_starts(config, args.episodes, args.seed)
    report = evaluate("analytic", EVADERS, config, starts, seed=args.seed)
    print_report(report)
    write_json(to_json(report), args.out / "summary.json")
    # A rendered episode: the first start the evader wins, against the plan-aware evader.
    plan_aware = report["episodes"]["plan_aware"]
    shown = next((e for e in plan_aware if e.outcome == "escaped"), plan_aware[0])
    game = raw_env(render_mode="rgb_array")
    pursuer, evader = (
        make_player(n, r, config) for n, r in [("analytic", "pursuer"), ("plan_aware", "evader")]
    )
    play_episode(game, pursuer, evader, (shown.pursuer_start, shown.evader_start))
    _save_png(render_frame(game, zoom_view(game)), args.out / "episode.png")
    part = compute_partition((-1.0, math.sqrt(3.0)), size=160, word_size=50)
    draw_partition(part, args.out / "partition.png")
    print(f"wrote {args.out}/summary.json, partition.png, episode.png")
    if args.train_steps:
        learned_evader(args.out, args.train_steps, args.seed, args.learned_episodes)


def learned_evader(out: Path, steps: int, seed: int, episodes: int) -> None:
    """Train a small evader against the open-loop pursuer, evaluate it, draw its figures."""
    from training.evaluation.plots import plot_curves, plot_trajectories, representative
    from training.sb3.loop import train  # lazily: SB3 and torch, for --train-steps > 0 only

    game = GameArgs(winnable_starts=True)
    run = RunArgs(
        total_timesteps=steps,
        seed=seed,
        runs_dir=out / "runs",
        experiment="demo_evader",
        checkpoint_every=steps,
        eval_every=max(steps // 8, 1),
        eval_episodes=20,
        layers=LayerArgs(heading_actions=True, value_shaping=True),
    )
    print(f"\ntraining a PPO evader for {steps} steps against the open-loop analytic pursuer")
    result = train(
        "evader", ["analytic"], game, AlgoArgs(), run, experiment="demo_evader", args=run
    )
    config = game.config()
    starts = draw_starts(config, episodes, seed + 1, game.start_rule())
    learned = str(result.model_path)
    report = evaluate("analytic", [learned, "plan_aware"], config, starts, seed=seed, record=True)
    print_report(report)
    write_json(to_json(report), out / "learned_evader.json")
    plot_curves([result.run_dir / "eval.csv"], out / "learning_curve.png", ["PPO evader"])
    plot_trajectories(
        representative(report["episodes"][learned], 3),
        config,
        out / "learned_trajectories.png",
        # The steps it took: PPO learns whole rollouts, past `steps` unless they divide it.
        f"PPO evader ({result.timesteps:,} steps) against the open-loop analytic pursuer",
    )
    print(f"wrote {out}/learned_evader.json, learning_curve.png, learned_trajectories.png")


def _save_png(frame: np.ndarray, path: Path) -> None:
    import pygame

    pygame.image.save(pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2))), str(path))


if __name__ == "__main__":
    main()
