"""The main job: the analytic dominant pursuer against the scripted evaders, with a report folder.

    python -m training.demo [--episodes 40] [--seed 0] [--out reports/demo]

Plays seeded random starts of the default game, each against every scripted evader, and writes
`summary.json` (per episode: start, evader, outcome, tracking time, the planner's t_f* and word;
in aggregate: escape rate and the ratio of tracking time to t_f*), `partition.png` (the paper's
Fig. 11 for one evader start) and `episode.png` (a rendered episode against the plan-aware evader).
Against the open-loop dominant pursuer no evader can break sight before t_f*, so every ratio is at
least 1 up to a step of discretisation, and the plan-aware evader's ratio shows how tight t_f* is.

Then it trains a small PPO evader against the open-loop pursuer (`--train-steps`, 0 to skip) on
starts the evader can win (`--winnable-starts` of the training scripts), evaluates it against the
plan-aware evader on fresh starts of that kind, and adds `learned_evader.json` (the evaluation of
`training.evaluate`), `learning_curve.png` (its ratio to t_f* over training) and
`learned_trajectories.png` (its episodes over the partition map); the run folder is `runs/`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np

from corner_env import GameConfig, raw_env
from policies import (
    DominantPursuer,
    PlanAwareEvader,
    RandomEvader,
    ShadowSeekingEvader,
    plan_pursuit,
)
from policies.partition import compute_partition, draw_partition

# Steps of the demo's evader training: `make demo` from a fresh clone then takes 5.8 to 6.6
# minutes on 2 cores, install included (two runs; the training itself 4.7 to 5.4), inside the ten
# the README promises.
DEMO_TRAIN_STEPS = 300_000
DEMO_EVAL_EPISODES = 50  # starts the learned evader is evaluated on

EVADERS = {
    "plan_aware": PlanAwareEvader,
    "shadow_seeking": ShadowSeekingEvader,
    "random": RandomEvader,
}


def run_episode(game: raw_env, evader_name: str, seed: int, render: bool = False) -> dict:
    """One episode of the open-loop dominant pursuer against the named scripted evader."""
    config = game.config
    pursuer = DominantPursuer(config)
    evader = EVADERS[evader_name](config)
    obs, infos = game.reset(seed=seed)
    p0 = tuple(float(v) for v in infos["pursuer"]["pursuer_position"])
    e0 = tuple(float(v) for v in infos["pursuer"]["evader_position"])
    plan = plan_pursuit(
        p0,
        e0,
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )
    tracked = 0.0
    info = infos["pursuer"]
    while game.agents:
        obs, rewards, _, _, infos = game.step(
            {"pursuer": pursuer(obs["pursuer"]), "evader": evader(obs["evader"])}
        )
        tracked += rewards["pursuer"]
        info = infos["pursuer"]
    frame = game.render() if render else None
    ratio = info["time"] / plan.tracking_time if info["outcome"] == "escaped" else None
    return {
        "seed": seed,
        "evader": evader_name,
        "pursuer_start": p0,
        "evader_start": e0,
        "outcome": info["outcome"],
        "time": info["time"],
        "return": tracked,
        "tf_star": plan.tracking_time if math.isfinite(plan.tracking_time) else "inf",
        "word": plan.word,
        "terminal": plan.terminal,
        "ratio": ratio,
        "frame": frame,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=40, help="random starts (>= 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first start")
    parser.add_argument("--out", type=Path, default=Path("reports/demo"))
    parser.add_argument(
        "--learned-episodes",
        type=int,
        default=DEMO_EVAL_EPISODES,
        help=f"starts the learned evader is evaluated on (>= 1; {DEMO_EVAL_EPISODES})",
    )
    parser.add_argument(
        "--train-steps",
        type=int,
        default=DEMO_TRAIN_STEPS,
        help=f"steps of the learned evader's training (>= 0, 0 skips it; {DEMO_TRAIN_STEPS})",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be a whole number >= 1")
    if args.learned_episodes < 1:
        parser.error("--learned-episodes must be a whole number >= 1")
    if args.train_steps < 0:
        parser.error("--train-steps must be a whole number >= 0")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    args.out.mkdir(parents=True, exist_ok=True)
    game = raw_env(render_mode="rgb_array")
    episodes = []
    for k in range(args.episodes):
        for name in EVADERS:
            episodes.append(run_episode(game, name, args.seed + k))
    summary: dict[str, dict] = {}
    print(f"{'evader':16s} {'episodes':>8s} {'escapes':>8s} {'min ratio':>10s} {'mean ratio':>10s}")
    for name in EVADERS:
        mine = [e for e in episodes if e["evader"] == name]
        ratios = [e["ratio"] for e in mine if e["ratio"] is not None]
        summary[name] = {
            "episodes": len(mine),
            "escape_rate": sum(e["outcome"] == "escaped" for e in mine) / len(mine),
            "min_ratio": min(ratios) if ratios else None,
            "mean_ratio": float(np.mean(ratios)) if ratios else None,
        }
        s = summary[name]
        fmt = lambda v: f"{v:10.3f}" if v is not None else f"{'-':>10s}"  # noqa: E731
        print(
            f"{name:16s} {s['episodes']:8d} {s['escape_rate']:8.2f} {fmt(s['min_ratio'])}"
            f" {fmt(s['mean_ratio'])}"
        )
    # A rendered episode: the first start the evader wins, against the plan-aware evader.
    losing = next(
        (e for e in episodes if e["evader"] == "plan_aware" and e["outcome"] == "escaped"),
        episodes[0],
    )
    shown = run_episode(game, "plan_aware", losing["seed"], render=True)
    _save_png(shown["frame"], args.out / "episode.png")
    part = compute_partition((-1.0, math.sqrt(3.0)), size=160, word_size=50)
    draw_partition(part, (-1.0, math.sqrt(3.0)), args.out / "partition.png")
    for e in episodes:
        e.pop("frame")
    config = GameConfig()
    report = {
        "config": {k: getattr(config, k) for k in config.__dataclass_fields__},
        "summary": summary,
        "episodes": episodes,
    }
    (args.out / "summary.json").write_text(json.dumps(report, indent=1))
    print(f"wrote {args.out}/summary.json, partition.png, episode.png")
    if args.train_steps:
        learned_evader(args.out, args.train_steps, args.seed, args.learned_episodes)


def learned_evader(out: Path, steps: int, seed: int, episodes: int) -> None:
    """Train a small evader against the open-loop pursuer, evaluate it, draw its figures."""
    from training.common import AlgoArgs, GameArgs, RunArgs
    from training.evaluate import draw_starts, evaluate, print_report, to_json
    from training.loop import train
    from training.plots import plot_curves, plot_trajectories

    game = GameArgs(winnable_starts=True)
    run = RunArgs(
        total_timesteps=steps,
        seed=seed,
        runs_dir=out / "runs",
        experiment="demo_evader",
        checkpoint_every=steps,
        eval_every=max(steps // 8, 1),
        eval_episodes=20,
        heading_actions=True,
        value_shaping=True,
    )
    print(f"\ntraining a PPO evader for {steps} steps against the open-loop analytic pursuer")
    result = train(
        "evader", ["analytic"], game, AlgoArgs(), run, experiment="demo_evader", args=run
    )
    config = game.config()
    starts = draw_starts(config, episodes, seed + 1, game.start_rule())
    learned = str(result.model_path)
    report = evaluate("analytic", [learned, "plan_aware"], config, starts, seed=seed, record=True)
    print_report(report, per_episode=False)
    (out / "learned_evader.json").write_text(json.dumps(to_json(report), indent=1))
    plot_curves([result.run_dir / "eval.csv"], out / "learning_curve.png", ["PPO evader"])
    shown = report["episodes"][learned][:3]
    plot_trajectories(
        shown,
        dict(
            corner_angle=config.corner_angle,
            pursuer_speed=config.pursuer_speed,
            evader_speed=config.evader_speed,
        ),
        out / "learned_trajectories.png",
        f"PPO evader ({steps} steps) against the open-loop analytic pursuer",
    )
    print(f"wrote {out}/learned_evader.json, learning_curve.png, learned_trajectories.png")


def _save_png(frame: np.ndarray, path: Path) -> None:
    import pygame

    pygame.image.save(pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2))), str(path))


if __name__ == "__main__":
    main()
