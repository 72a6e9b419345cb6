"""Planner speed: one plan, the vectorised value, a 200 x 200 map, side by side with env steps.

    python benchmarks/bench_planner.py [--starts 400] [--seed 0]

Absolute times drift on shared machines, so the same run also times one environment step with
random actions: the ratio plan / step is what the feedback pursuer (one plan per step) adds.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from corner_env import parallel_env
from policies import plan_pursuit, tracking_time
from policies.spirals import spiral_family


def random_starts(
    n: int, seed: int, evader_wins: bool = False
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Visible starts of the default game outside S*; with `evader_wins`, only those the evader
    wins (they need the whole search: no straight leg into S* short-cuts it)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        fp, fe = rng.uniform(-math.pi / 2, math.pi, 2)
        rp, re = rng.uniform(1, 7), rng.uniform(1, 5)
        p = (rp * math.cos(fp), rp * math.sin(fp))
        e = (re * math.cos(fe), re * math.sin(fe))
        plan = plan_pursuit(p, e)
        if plan.terminal == "hidden" or 0 <= fp <= math.pi / 2:
            continue
        if evader_wins and plan.pursuer_wins:
            continue
        out.append((p, e))
    return out


def time_plans(starts: list) -> tuple[float, dict[str, int]]:
    words: dict[str, int] = {}
    t0 = time.perf_counter()
    for p, e in starts:
        plan = plan_pursuit(p, e)
        key = f"{plan.word}/{plan.terminal}"
        words[key] = words.get(key, 0) + 1
    return (time.perf_counter() - t0) / len(starts), words


def time_env_step(steps: int = 2000) -> float:
    env = parallel_env()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    done = 0
    start = time.perf_counter()
    while done < steps:
        if not env.agents:
            env.reset(seed=done)
        env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        done += 1
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--starts",
        type=int,
        default=400,
        help="random starts timed, of each kind (any start, evader wins), >= 1 (default: 400)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the random starts, >= 0 (default: 0)"
    )
    args = parser.parse_args()
    t0 = time.perf_counter()
    spiral_family()
    build = time.perf_counter() - t0
    per_plan, words = time_plans(random_starts(args.starts, args.seed))
    per_losing, losing_words = time_plans(random_starts(args.starts, args.seed, evader_wins=True))
    xs = np.linspace(-8, 8, 200)
    gx, gy = np.meshgrid(xs, xs)
    grid = np.stack([gx, gy], -1)[~((gx < 0) & (gy < 0))]
    t0 = time.perf_counter()
    tracking_time(grid, (-1.0, math.sqrt(3.0)))
    per_map = time.perf_counter() - t0
    per_step = time_env_step()
    print(f"spiral family built once in      {build * 1e3:8.1f} ms")
    print(f"plan_pursuit, mean, any start         {per_plan * 1e3:8.3f} ms  {words}")
    print(f"plan_pursuit, mean, evader wins       {per_losing * 1e3:8.3f} ms  {losing_words}")
    print(f"200 x 200 value map ({len(grid)} starts)  {per_map:8.2f} s")
    print(f"env step (random actions)        {per_step * 1e3:8.3f} ms")
    ratios = f"{per_plan / per_step:6.1f} {per_losing / per_step:6.1f}"
    print(f"ratio plan / env step (any start, evader wins) {ratios}")


if __name__ == "__main__":
    main()
