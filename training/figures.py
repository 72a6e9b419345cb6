"""Regenerate every figure of the docs (docs/*.png), each with the command its caption names.

    python -m training.figures [--out docs] [--evader-run runs/<run>] [--train-steps 300000]

- `environment_frame.png`: the mid-episode frame of `python -m corner_env.play`;
- `episode.png`: the analytic pursuer from (1.66, -2.85) against the plan-aware evader from
  (-1, 1.732), the planner page's example, its last frame zoomed to the episode;
- `partition.png`: `python -m policies.partition --evader -1 1.732`;
- `evader_learning_curve.png` and `evader_trajectories.png`: `python -m training.evaluation.plots
  curve` and `trajectories` for a PPO evader against the open-loop analytic pursuer. Without
  `--evader-run` this trains one first with `python -m training.train_evader`, `--train-steps`
  steps (minutes on 2 cores for the default), into `--runs-dir`, evaluated every eighth of them
  and at the end on FIGURE_EVAL_EPISODES starts (the curve's legend says how many of each). Pass
  `--evader-run` to draw a run of your own instead (its `eval.csv` and `model.zip`).

`--small` draws everything at a tiny size (coarse maps, a 512-step evader), to check that the
command runs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

PAPER_EXAMPLE = {
    "pursuer": (1.66, -2.85),
    "evader": (-1.0, 1.732),
}  # docs/planner.md's plan_pursuit
FIGURE_TRAIN_STEPS = 300_000  # the demo's evader
# Starts of each of the figure evader's evaluations: with 20 a point of the curve moved by chance
# as much as training moved it over the last evaluations.
FIGURE_EVAL_EPISODES = 50
SMALL_TRAIN_STEPS = 512
# With --small: PPO rollouts and updates as small as they go, so that the check takes seconds.
SMALL_PPO = ["--n-envs", "2", "--n-steps", "128", "--batch-size", "64", "--n-epochs", "2"]
SMALL_GAME = ["--max-cycles", "100"]  # 5-s episodes: an untrained evader plays the horizon out
EVAL_SEED = 20_000  # the training page's evaluation starts: the trajectories are some of them
FIGURES = (
    "environment_frame.png",
    "episode.png",
    "partition.png",
    "evader_learning_curve.png",
    "evader_trajectories.png",
)


def environment_frame(out: Path) -> Path:
    """The mid-episode frame `python -m corner_env.play` writes, copied to `out`."""
    from corner_env import play

    with tempfile.TemporaryDirectory() as folder:
        play.play(Path(folder), seed=0, random_start=False, gif=False)  # the command's defaults
        shutil.copyfile(Path(folder) / "corner_tracking_mid.png", out)
    return out


def episode(out: Path) -> Path:
    """The open-loop analytic pursuer against the plan-aware evader from the planner page's example
    start, its last frame zoomed to the episode."""
    import pygame

    from corner_env import raw_env
    from corner_env.render import render_frame, zoom_view
    from policies import DominantPursuer, PlanAwareEvader

    game = raw_env(render_mode="rgb_array")
    pursuer, evader = DominantPursuer(game.config), PlanAwareEvader(game.config)
    observations, _ = game.reset(options=PAPER_EXAMPLE)
    while game.agents:
        observations, *_ = game.step(
            {"pursuer": pursuer(observations["pursuer"]), "evader": evader(observations["evader"])}
        )
    frame = render_frame(game, zoom_view(game))
    game.close()
    pygame.image.save(pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2))), str(out))
    return out


def partition(out: Path, small: bool) -> Path:
    """`python -m policies.partition --evader -1 1.732` (coarse grids when `small`)."""
    from policies import partition as command

    sizes = ["--size", "40", "--word-size", "12"] if small else []
    command.main(["--evader", "-1", "1.732", *sizes, "--out", str(out)])
    return out


def train_evader(steps: int, runs_dir: Path, small: bool) -> Path:
    """`python -m training.train_evader` for `steps` steps, evaluated every eighth of them and at
    the end on FIGURE_EVAL_EPISODES starts (every half on 4, with SMALL_PPO, when `small`);
    returns the run folder."""
    from training import train_evader as command

    result = command.main(
        [
            "--total-timesteps",
            str(steps),
            "--experiment",
            "figures_evader",
            "--runs-dir",
            str(runs_dir),
            "--eval-every",
            str(max(steps // (2 if small else 8), 1)),
            "--eval-episodes",
            "4" if small else str(FIGURE_EVAL_EPISODES),
            *(SMALL_PPO + SMALL_GAME if small else []),
        ]
    )
    return result.run_dir


def learned_evader(run_dir: Path, out: Path, small: bool) -> list[Path]:
    """The learning curve and trajectories of the run's evader against the analytic pursuer."""
    from training.evaluation import plots

    model = run_dir / "model.zip"
    steps = int(plots.read_curve(run_dir / "eval.csv")["timesteps"][-1])
    curve = plots.main(
        [
            "curve",
            str(run_dir / "eval.csv"),
            "--labels",
            "PPO evader",
            "--out",
            str(out / "evader_learning_curve.png"),
        ]
    )
    paths = plots.main(
        [
            "trajectories",
            "--pursuer",
            "analytic",
            "--evader",
            str(model),
            "--episodes",
            "2" if small else "4",
            "--seed",
            str(EVAL_SEED),
            "--title",
            f"PPO evader after {steps:,} steps against the open-loop analytic pursuer",
            "--out",
            str(out / "evader_trajectories.png"),
            *(SMALL_GAME if small else []),
        ]
    )
    return [curve, paths]


def main(argv: Sequence[str] | None = None) -> list[Path]:
    parser = argparse.ArgumentParser(
        prog="python -m training.figures",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--out", type=Path, default=Path("docs"), help="folder of the figures (default: docs)"
    )
    parser.add_argument(
        "--evader-run",
        type=Path,
        default=None,
        help="a training run folder with eval.csv and model.zip (default: train one)",
    )
    parser.add_argument(
        "--train-steps",
        type=int,
        default=None,
        help=f"steps of the evader trained without --evader-run, >= 1 (default: "
        f"{FIGURE_TRAIN_STEPS}, {SMALL_TRAIN_STEPS} with --small)",
    )
    parser.add_argument(
        "--runs-dir",
        type=Path,
        default=Path("reports/figures/runs"),
        help="where that evader's run folder goes (default: reports/figures/runs)",
    )
    parser.add_argument(
        "--small", action="store_true", help="tiny maps and evader, to check that it runs"
    )
    args = parser.parse_args(argv)
    steps = args.train_steps
    if steps is None:
        steps = SMALL_TRAIN_STEPS if args.small else FIGURE_TRAIN_STEPS
    if steps < 1:
        parser.error(f"--train-steps must be a whole number >= 1, got {steps}")
    if args.evader_run is not None:
        if args.train_steps is not None:
            parser.error("--train-steps trains an evader; --evader-run draws one already trained")
        for name in ("eval.csv", "model.zip"):
            if not (args.evader_run / name).is_file():
                parser.error(f"--evader-run: no {name} in {str(args.evader_run)!r}")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import torch

    # One torch thread: torch's own threads fight the env for two cores, many times slower
    # (training sets it too; the trajectories of an --evader-run are played without training).
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    written = [
        environment_frame(args.out / "environment_frame.png"),
        episode(args.out / "episode.png"),
        partition(args.out / "partition.png", args.small),
    ]
    run_dir = args.evader_run or train_evader(steps, args.runs_dir, args.small)
    written += learned_evader(run_dir, args.out, args.small)
    for path in written:
        print(f"wrote {path} ({path.stat().st_size // 1024} KB)")
    return written


if __name__ == "__main__":
    main()
