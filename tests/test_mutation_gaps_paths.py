"""Plans where mutation testing (tools/mutation.py) found no test: after the plan's last segment
the velocity is still the derivative of the position (standing still in S*, coasting when lost)."""

from __future__ import annotations

import numpy as np
import pytest

from policies import plan_pursuit

WON = ((2.0, -3.0), (1.0, 2.0))  # the pursuer reaches S*
CORNER = ((2.03, -5.26), (1.04, 2.25))  # the evader escapes round the corner at t_f* ~ 4.1 s
BAR = ((-4.69, 3.39), (2.63, -1.07))  # the evader escapes across the bar at t_f* ~ 4.0 s


@pytest.mark.parametrize(("start", "terminal"), [(WON, "star"), (CORNER, "corner"), (BAR, "bar")])
def test_velocity_is_the_derivative_of_position_past_the_plan(start, terminal) -> None:
    plan = plan_pursuit(*start)
    assert plan.terminal == terminal and plan.segments
    h = 1e-6
    for t in (0.5 * plan.duration, plan.duration + 0.5, plan.duration + 3.0):
        slope = (np.subtract(plan.position(t + h), plan.position(t - h))) / (2 * h)
        np.testing.assert_allclose(plan.velocity(t), slope, atol=1e-6)
    if terminal == "star":
        assert plan.velocity(plan.duration + 1.0) == (0.0, 0.0)
