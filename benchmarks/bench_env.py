"""Env steps per second with random actions, no rendering, beside MPE's simple_tag as a yardstick.

    python benchmarks/bench_env.py [--seconds 5]

`--seconds` is a floor, not a cap: each env runs whole passes over a bank of pre-drawn actions
(a test runs it with a tiny value to check that the script works).

Both envs are stepped through their parallel API with actions drawn up front (so the figure is the
env's cost, not the sampler's) and reset whenever an episode ends, resets included in the time.
simple_tag (package mpe2, `simple_tag_v4` since mpe2 1.2) runs with continuous actions and its
default four agents.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable

import numpy as np

ACTION_BANK = 4096  # pre-drawn joint actions, cycled through

# How to install the yardstick where it is missing: the dev extra, from the clone.
MPE2_MISSING = 'error: {script} needs mpe2, its yardstick: pip install -e ".[dev]"'


def require_mpe2(script: str) -> None:
    """Exit with one line naming the extra to install (status 2) unless mpe2 is installed."""
    try:
        import mpe2  # noqa: F401
    except ImportError:
        print(MPE2_MISSING.format(script=script), file=sys.stderr)
        raise SystemExit(2) from None


def check_seconds(parser: argparse.ArgumentParser, name: str, seconds: float) -> None:
    """parser.error unless `seconds` (the value of option `name`) is a finite number > 0."""
    if not seconds > 0:  # also rejects nan
        parser.error(f"{name} must be > 0, got {seconds}")
    if not math.isfinite(seconds):
        parser.error(f"{name} must be a finite number > 0, got {seconds}")


def steps_per_second(make_env: Callable[[], object], low: float, seconds: float) -> float:
    """Step `make_env()` with uniform random actions in [low, 1] for `seconds`; steps per second."""
    game = make_env()
    game.reset(seed=0)
    rng = np.random.default_rng(0)
    agents = list(game.agents)
    shapes = {agent: game.action_space(agent).shape for agent in agents}
    bank = [
        {agent: rng.uniform(low, 1.0, shapes[agent]).astype(np.float32) for agent in agents}
        for _ in range(ACTION_BANK)
    ]
    steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for actions in bank:
            game.step(actions)
            if not game.agents:
                game.reset()
        steps += ACTION_BANK
        now = time.perf_counter()
        if now >= deadline:
            return steps / (now - start)


def main(argv: list[str] | None = None) -> None:
    """Print both rates and their ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds", type=float, default=5.0, help="least wall time per env, > 0 (default: 5)"
    )
    args = parser.parse_args(argv)
    check_seconds(parser, "--seconds", args.seconds)
    require_mpe2("benchmarks/bench_env.py")
    from mpe2 import simple_tag_v4

    from corner_env import parallel_env

    ours = steps_per_second(parallel_env, -1.0, args.seconds)
    yardstick = steps_per_second(
        lambda: simple_tag_v4.parallel_env(continuous_actions=True), 0.0, args.seconds
    )
    print(f"corner_tracking_v1: {ours:10.0f} steps/s")
    print(f"mpe2 simple_tag_v4: {yardstick:10.0f} steps/s (continuous actions)")
    print(f"ratio:              {ours / yardstick:10.1f}x")


if __name__ == "__main__":
    main()
