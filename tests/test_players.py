"""The dominant pursuer and the scripted evaders, played in the real environment."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from corner_env import GameConfig, decode_observation, parallel_env
from policies import (
    DominantPursuer,
    PlanAwareEvader,
    RandomEvader,
    ShadowSeekingEvader,
    StraightEvader,
    plan_pursuit,
)

CONFIG = GameConfig()


def starts(
    n: int, seed: int, terminal: str
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Random visible starts whose plan ends as `terminal`, pursuer in either component."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        fe = rng.uniform(-math.pi / 2, math.pi)
        fp = rng.uniform(-math.pi / 2, math.pi)
        e = (rng.uniform(1, 5) * math.cos(fe), rng.uniform(1, 5) * math.sin(fe))
        r = rng.uniform(2, 8)
        p = (r * math.cos(fp), r * math.sin(fp))
        plan = plan_pursuit(p, e)
        if plan.terminal == terminal and (terminal == "star" or plan.tracking_time > 0.3):
            out.append((p, e))
    return out


def play(pursuer, evader, p0, e0, config=CONFIG):
    env = parallel_env(**{k: getattr(config, k) for k in ("evader_speed", "corner_angle")})
    obs, _ = env.reset(seed=0, options={"pursuer": p0, "evader": e0})
    pursuer.reset()
    evader.reset()
    info = {}
    while env.agents:
        obs, _, _, _, info = env.step(
            {"pursuer": pursuer(obs["pursuer"]), "evader": evader(obs["evader"])}
        )
    return info["pursuer"]["outcome"], info["pursuer"]["time"]


def evader_suite(seed: int):
    yield PlanAwareEvader(CONFIG)
    yield ShadowSeekingEvader(CONFIG)
    yield RandomEvader(CONFIG, seed=seed)
    for k in range(8):
        yield StraightEvader(CONFIG, direction=k * math.pi / 4)


@pytest.mark.parametrize("terminal", ["bar", "star"])
def test_open_loop_pursuer_keeps_sight_until_tf(terminal):
    dt = CONFIG.dt
    for i, (p0, e0) in enumerate(starts(3, 10 + len(terminal), terminal)):
        plan = plan_pursuit(p0, e0)
        for evader in evader_suite(i):
            outcome, t = play(DominantPursuer(CONFIG), evader, p0, e0)
            if outcome == "escaped":
                assert t >= plan.tracking_time - 2 * dt, (p0, e0, type(evader).__name__, t)
            else:
                assert outcome in ("pursuer_in_star", "timeout")


def test_plan_aware_evader_breaks_sight_right_after_tf():
    for p0, e0 in starts(6, 3, "bar"):
        plan = plan_pursuit(p0, e0)
        outcome, t = play(DominantPursuer(CONFIG), PlanAwareEvader(CONFIG), p0, e0)
        assert outcome == "escaped"
        assert plan.tracking_time - 2 * CONFIG.dt <= t <= plan.tracking_time + 3 * CONFIG.dt


def test_feedback_guarantee_never_shrinks():
    for p0, e0 in starts(2, 5, "bar"):
        env = parallel_env()
        obs, _ = env.reset(seed=0, options={"pursuer": p0, "evader": e0})
        pursuer = DominantPursuer(CONFIG, feedback=True)
        evader = ShadowSeekingEvader(CONFIG)
        guarantees = []
        while env.agents:
            action = pursuer(obs["pursuer"])
            now = decode_observation(obs["pursuer"], CONFIG).time
            guarantees.append(now + pursuer.plan.tracking_time)
            obs, _, _, _, _ = env.step({"pursuer": action, "evader": evader(obs["evader"])})
        g = np.minimum(np.array(guarantees), 1e9)  # a win (inf) is the largest guarantee
        initial = plan_pursuit(p0, e0).tracking_time
        assert g[0] == pytest.approx(initial, rel=1e-6)
        # Non-decreasing up to the discretisation of one step's motion.
        assert np.all(np.diff(g) >= -2 * CONFIG.dt * CONFIG.evader_speed)
        assert g[-1] >= initial - CONFIG.dt
