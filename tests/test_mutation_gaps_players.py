"""Players where mutation testing (tools/mutation.py) found no test: a player never reset between
episodes still plays each episode from its own start (it reads the start from the observation)."""

from __future__ import annotations

import numpy as np
import pytest

from corner_env import GameConfig, parallel_env
from policies import DominantPursuer, PlanAwareEvader, plan_pursuit

CONFIG = GameConfig()
# Two winnable starts (finite t_f* of about 4.1 s and 1.8 s), the pursuer in either component.
FIRST = ((2.03, -5.26), (1.04, 2.25))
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
    first, second = plan_pursuit(*FIRST).tracking_time, plan_pursuit(*SECOND).tracking_time
    assert abs(first - second) > 0.1  # the two starts are told apart by their values
    assert pursuer.plan.tracking_time == pytest.approx(second, rel=1e-6)
    np.testing.assert_array_equal(action, PlanAwareEvader(CONFIG).act(observations["evader"]))
