"""Planner speed: plans per word at several corner angles and speed ratios, the spiral family, a
200 x 200 value map, side by side with environment steps.

    python benchmarks/bench_planner.py [--starts 100] [--seed 0]

Starts: at each corner angle of ANGLES and speed ratio v_e / v_p of RATIOS, `--starts` random
visible starts outside S* (pursuer and evader anywhere), and as many near the evader's bar (where
the words that ride it occur). Reported: the mean time per plan over the random starts, and the
mean and the largest time per (word, terminal) over all. Absolute times drift on shared machines,
so the same run also times one environment step with random actions: the ratio plan / step is
what the feedback pursuer (one plan per step) adds.

The value in bulk (`game_values`, one evader per game, as training's value shaping needs it):
microseconds per game at 1, 64, 1,024 and 4,096 games per call, beside `plan_pursuit` one game at
a time on the same kind of states, and what share of the games ride a spiral (the exact ride is a
Python loop per game) and of the bulk time the rides take. States like training's: both agents
at random free places of the arena, and the states along episodes of a random evader against the
open-loop analytic pursuer (the batched engine), at the default game and at a narrow corner with
a fast evader, where rides are most frequent.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict

import numpy as np

import policies.solver
from corner_env import GameConfig, parallel_env
from corner_env.batched import BatchedGame
from corner_env.geometry import in_obstacle
from policies import plan_pursuit, tracking_time
from policies.batched_players import BatchedDominantPursuer, BatchedRandomEvader
from policies.spirals import build_spiral_family, spiral_family
from policies.value import game_values

ANGLES = (0.4, 0.7, math.pi / 2, 2 * math.pi / 3, 2.6)
RATIOS = (0.3, 0.6, 1.0, 1.5)
BULK_SIZES = (1, 64, 1024, 4096)  # games per `game_values` call
BULK_GAMES = 4096  # states per kind
SINGLE_GAMES = 256  # of them, valued one at a time (by plan_pursuit and by game_values)
# The default game, and a narrow corner with an evader as fast as the pursuer (most rides).
BULK_CONFIGS = (GameConfig(), GameConfig(corner_angle=0.6, evader_speed=1.0))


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


def arena_states(config: GameConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """BULK_GAMES games with both agents at uniform random free places of the arena."""

    def free() -> np.ndarray:
        h = config.arena_half_width
        q = rng.uniform(-h, h, (4 * BULK_GAMES, 2))
        return q[~in_obstacle(q[:, 0], q[:, 1], config.corner_angle)][:BULK_GAMES]

    return free(), free()


def episode_states(config: GameConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """BULK_GAMES states (in sight, running) along episodes of a random evader against the
    open-loop analytic pursuer, 64 games in the batched engine, drawn from every step."""
    n = 64
    game = BatchedGame(n, config, seed=seed)
    pursuer = BatchedDominantPursuer(config, n)
    evader = BatchedRandomEvader(config, n, seeds=np.arange(seed, seed + n))
    observations = game.reset()
    pursuer.reset(np.arange(n), observations)
    evader.reset(np.arange(n), observations)
    pursuers, evaders = [], []
    while sum(map(len, pursuers)) < 4 * BULK_GAMES:
        observations = game.step(pursuer.act(observations), evader.act(observations)).observations
        live = game.running & game.los
        pursuers.append(np.array(game.pursuer[live]))
        evaders.append(np.array(game.evader[live]))
        ended = np.flatnonzero(~game.running)
        if ended.size:
            observations = game.reset(ended)
            pursuer.reset(ended, observations)
            evader.reset(ended, observations)
    pick = np.random.default_rng(seed).permutation(4 * BULK_GAMES)[:BULK_GAMES]
    return np.concatenate(pursuers)[pick], np.concatenate(evaders)[pick]


def ride_share(pursuers: np.ndarray, evaders: np.ndarray, game: dict) -> tuple[float, float]:
    """Share of the games whose value rides a spiral, and of the bulk time the rides take
    (counted by wrapping the planner's `_rides`, in an untimed call of its own)."""
    rides = policies.solver._rides
    spent = [0.0, 0]

    def timed(theta1: np.ndarray, *args: np.ndarray) -> list:
        t0 = time.perf_counter()
        out = rides(theta1, *args)
        spent[0] += time.perf_counter() - t0
        spent[1] += theta1.size
        return out

    policies.solver._rides = timed
    try:
        t0 = time.perf_counter()
        game_values(pursuers, evaders, **game)
        total = time.perf_counter() - t0
    finally:
        policies.solver._rides = rides
    return spent[1] / len(pursuers), spent[0] / total


def time_bulk(pursuers: np.ndarray, evaders: np.ndarray, game: dict) -> dict[str, float]:
    """Microseconds per game: game_values at each of BULK_SIZES games per call, plan_pursuit one
    game at a time (the first SINGLE_GAMES games, as game_values at 1)."""
    out = {}
    for size in BULK_SIZES:
        games = SINGLE_GAMES if size == 1 else len(pursuers)
        t0 = time.perf_counter()
        for start in range(0, games, size):
            game_values(pursuers[start : start + size], evaders[start : start + size], **game)
        out[f"bulk {size}"] = (time.perf_counter() - t0) / games * 1e6
    t0 = time.perf_counter()
    for p, e in zip(pursuers[:SINGLE_GAMES], evaders[:SINGLE_GAMES], strict=True):
        plan_pursuit(p, e, **game)
    out["plan_pursuit"] = (time.perf_counter() - t0) / SINGLE_GAMES * 1e6
    return out


def bulk_table(seed: int) -> list[str]:
    """The bulk value's lines of the report, one per kind of state and game."""
    rng = np.random.default_rng(seed)
    columns = ["rides", "ride time", *(f"x{size}" for size in BULK_SIZES), "plan", "plan/x4096"]
    lines = [
        "game_values, us per game at N games per call, beside plan_pursuit one at a time:",
        f"  {'states':34s} " + " ".join(f"{c:>{max(len(c), 7)}s}" for c in columns),
    ]
    for config in BULK_CONFIGS:
        game = {
            "corner_angle": config.corner_angle,
            "pursuer_speed": config.pursuer_speed,
            "evader_speed": config.evader_speed,
        }
        label = f"alpha {config.corner_angle:.2f} v_e/v_p {config.evader_speed:.1f}"
        for kind, (p, e) in (
            ("arena", arena_states(config, rng)),
            ("episodes", episode_states(config, seed)),
        ):
            rides, ride_time = ride_share(p, e, game)
            us = time_bulk(p, e, game)
            cells = " ".join(f"{us[f'bulk {size}']:7.1f}" for size in BULK_SIZES)
            lines.append(
                f"  {kind + ', ' + label:34s} {rides:7.1%} {ride_time:9.0%} {cells} "
                f"{us['plan_pursuit']:7.1f} {us['plan_pursuit'] / us['bulk 4096']:10.1f}"
            )
    return lines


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


def main(argv: list[str] | None = None) -> None:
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
    args = parser.parse_args(argv)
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
    bulk = bulk_table(args.seed)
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
    print("\n".join(bulk))


if __name__ == "__main__":
    main()
