"""Players where mutation testing (tools/mutation.py) found no test: a player never reset between
episodes still plays each episode from its own start (it reads the start from the observation);
the shadow-seeking evader heads for the corner when the shadow's ray is more than a right angle
away."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corner_env import GameConfig, parallel_env
from policies import DominantPursuer, PlanAwareEvader, ShadowSeekingEvader, plan_pursuit

CONFIG = GameConfig()
# Two winnable starts, t_f* about 4.0 s (ends at the bar) and 1.8 s (at the corner), the pursuer
# in either component.
FIRST = ((-4.69, 3.39), (2.63, -1.07))
SECOND = ((-5.29, 2.56), (-1.0, 0.34))


def test_players_never_reset_replan_for_a_new_start() -> None:
    env = parallel_env()
    pursuer, evader = DominantPursuer(CONFIG), PlanAwareEvader(CONFIG)
    observations, _ = env.reset(options={"pursuer": FIRST[0], "evader": FIRST[1]})
    pursuer.act(observations["pursuer"])
    evader.act(observations["evader"])
    observations, _ = env.reset(options={"pursuer": SECOND[0], "evader": SECOND[1]})
    action = evader.act(observations["evader"])  # no reset() in between
    pursuer.act(observations["pursuer"])
    first, second = plan_pursuit(*FIRST), plan_pursuit(*SECOND)
    assert (first.terminal, second.terminal) == ("bar", "corner")  # two attacks: two headings
    first, second = first.tracking_time, second.tracking_time
    assert abs(first - second) > 0.1  # the two starts are told apart by their values
    assert pursuer.plan.tracking_time == pytest.approx(second, rel=1e-6)
    np.testing.assert_array_equal(action, PlanAwareEvader(CONFIG).act(observations["evader"]))


@pytest.mark.parametrize("start", [((2.0, -3.0), (2.0, -1.0)), ((1.0, -4.0), (3.0, -1.0))])
def test_shadow_seeking_evader_runs_for_the_corner_when_the_shadow_is_behind_it(start) -> None:
    # D(x) of docs/planner.md: the shadow's boundary ray points away from the pursuer; more than a
    # right angle from the evader, the nearest shadow point is the corner, |e| away.
    (p, e), env = start, parallel_env()
    ray = math.atan2(p[1], p[0]) + math.pi
    assert ray - math.atan2(e[1], e[0]) > math.pi / 2
    observations, _ = env.reset(options={"pursuer": p, "evader": e})
    evader = ShadowSeekingEvader(CONFIG)
    while env.agents:  # against a pursuer that stands still
        actions = {"pursuer": np.zeros(2), "evader": evader(observations["evader"])}
        observations, _, _, _, infos = env.step(actions)
    at_corner = math.hypot(*e) / CONFIG.evader_speed
    assert infos["pursuer"]["outcome"] == "escaped"
    assert at_corner <= infos["pursuer"]["time"] <= at_corner + 2 * CONFIG.dt
