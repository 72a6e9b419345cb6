"""Planner speed: plans per word at several corner angles and speed ratios, the spiral family, a
200 x 200 value map, side by side with environment steps.

    python benchmarks/bench_planner.py [--starts 100] [--seed 0]

Starts: at each corner angle of ANGLES and speed ratio v_e / v_p of RATIOS, `--starts` random
visible starts outside S* (pursuer and evader anywhere), and as many near the evader's bar (where
the words that ride it occur). Reported: the mean time per plan over the random starts, and the
mean and the largest time per (word, terminal) over all. Absolute times drift on shared machines,
so the same run also times one environment step with random actions: the ratio plan / step is
what the feedback pursuer (one plan per step) adds.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict

import numpy as np

from corner_env import parallel_env
from policies import plan_pursuit, tracking_time
from policies.spirals import build_spiral_family, spiral_family

ANGLES = (0.4, 0.7, math.pi / 2, 2 * math.pi / 3, 2.6)
RATIOS = (0.3, 0.6, 1.0, 1.5)


def random_start(rng: np.random.Generator, alpha: float, near_bar: bool):
    """A pursuer below or above the corner (outside S*) and an evader anywhere in free space;
    with `near_bar`, the pursuer on or just ahead of the evader's initial bar."""
    fe, re = rng.uniform(alpha - math.pi, math.pi), rng.uniform(0.5, 4.0)
    if near_bar and fe - math.pi > alpha - math.pi:
        ahead = 1e-9 if rng.random() < 0.3 else rng.uniform(0.0, 0.1)
        fp, rp = fe - math.pi + ahead, re * rng.uniform(0.3, 1.2)
    else:
        fp, rp = rng.uniform(alpha - math.pi, 0.0), rng.uniform(0.5, 7.0)
    p, e = (rp * math.cos(fp), rp * math.sin(fp)), (re * math.cos(fe), re * math.sin(fe))
    if rng.random() < 0.5:  # above the corner: reflected across the bisector of S*
        c, s = math.cos(alpha), math.sin(alpha)
        p, e = (
            (c * p[0] + s * p[1], s * p[0] - c * p[1]),
            (c * e[0] + s * e[1], s * e[0] - c * e[1]),
        )
    return p, e


def time_plans(n: int, seed: int) -> tuple[float, dict[str, list[float]]]:
    """Mean seconds per plan over the random starts, and every plan's time by word/terminal."""
    rng = np.random.default_rng(seed)
    by_kind: dict[str, list[float]] = defaultdict(list)
    plain: list[float] = []
    for alpha in ANGLES:
        for ratio in RATIOS:
            for near_bar in (False, True):
                done = 0
                while done < n:
                    p, e = random_start(rng, alpha, near_bar)
                    # the near-bar radius is in units of v_p R_e / v_e
                    if near_bar:
                        p = (p[0] / ratio, p[1] / ratio)
                    t0 = time.perf_counter()
                    plan = plan_pursuit(
                        p, e, corner_angle=alpha, evader_speed=0.6 * ratio, pursuer_speed=0.6
                    )
                    spent = time.perf_counter() - t0
                    if plan.terminal == "hidden" or plan.word == "S*":
                        continue
                    done += 1
                    by_kind[f"{plan.word}/{plan.terminal}"].append(spent)
                    if not near_bar:
                        plain.append(spent)
    return float(np.mean(plain)), by_kind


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
        default=100,
        help="random starts per corner angle and speed ratio, of each kind (anywhere, near the "
        "bar), >= 1 (default: 100)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the random starts, >= 0 (default: 0)"
    )
    args = parser.parse_args()
    if args.starts < 1:
        parser.error(f"--starts must be >= 1, got {args.starts}")
    if args.seed < 0:
        parser.error(f"--seed must be >= 0, got {args.seed}")
    t0 = time.perf_counter()
    spiral_family()  # from the cache file when there is one
    load = time.perf_counter() - t0
    t0 = time.perf_counter()
    build_spiral_family()
    build = time.perf_counter() - t0
    per_plan, by_kind = time_plans(args.starts, args.seed)
    xs = np.linspace(-8, 8, 200)
    gx, gy = np.meshgrid(xs, xs)
    grid = np.stack([gx, gy], -1)[~((gx < 0) & (gy < 0))]
    t0 = time.perf_counter()
    tracking_time(grid, (-1.0, math.sqrt(3.0)))
    per_map = time.perf_counter() - t0
    per_step = time_env_step()
    print(
        f"spiral family: first use {load * 1e3:.0f} ms (built from scratch: {build * 1e3:.0f} ms)"
    )
    print(f"plan_pursuit, mean over random starts: {per_plan * 1e3:.3f} ms")
    print("plan_pursuit by word/terminal (all starts): count, mean ms, max ms")
    for kind, times in sorted(by_kind.items(), key=lambda kv: -len(kv[1])):
        print(
            f"  {kind:16s} {len(times):5d} {np.mean(times) * 1e3:8.3f} {np.max(times) * 1e3:8.3f}"
        )
    print(f"200 x 200 value map ({len(grid)} starts): {per_map:.2f} s")
    print(f"env step (random actions): {per_step * 1e3:.3f} ms")
    print(f"ratio mean plan / env step: {per_plan / per_step:.1f}")


if __name__ == "__main__":
    main()
