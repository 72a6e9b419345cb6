"""Planner behaviour that mutation testing (tools/mutation.py) found no test for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies import plan_pursuit
from policies.value import game_values


def _sees_all_free_space(point: tuple[float, float], corner_angle: float) -> bool:
    """Brute force: the segment from `point` to each of many free points misses the open
    obstacle (polar angles strictly inside (pi, pi + corner_angle)), sampled along its length."""
    rng = np.random.default_rng(0)
    angle = rng.uniform(corner_angle - math.pi, math.pi, 4000)
    radius = rng.uniform(0.01, 6.0, 4000)
    targets = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    f = np.linspace(0.0, 1.0, 257)[None, :, None]
    pts = np.asarray(point)[None, None, :] + f * (targets[:, None, :] - np.asarray(point))
    into = np.mod(np.arctan2(pts[..., 1], pts[..., 0]) - math.pi, 2 * math.pi)
    inside = (
        (into > 1e-12) & (into < corner_angle - 1e-12) & (np.hypot(pts[..., 0], pts[..., 1]) > 1e-9)
    )
    return not inside.any()


# Pursuers exactly on S*'s two boundary rays (polar angles 0 and corner_angle, exact in floats).
ON_BOUNDARY = [(math.pi / 2, (2.0, 0.0)), (math.pi / 2, (0.0, 3.0)), (0.7, (1.5, 0.0))]


@pytest.mark.parametrize(("corner_angle", "pursuer"), ON_BOUNDARY)
def test_a_pursuer_on_s_stars_boundary_is_in_s_star(corner_angle, pursuer) -> None:
    """S* is closed: from its boundary rays (the obstacle's edges produced) all of free space is
    in view, so the pursuer has won at once and holds still (the open region would send it on a
    needless leg inside)."""
    assert _sees_all_free_space(pursuer, corner_angle)
    evaders = [(-1.0, 1.0), (1.0, -1.0), (0.5, 3.0), (1.0, 1.0)]
    for evader in evaders:
        plan = plan_pursuit(pursuer, evader, corner_angle=corner_angle)
        assert plan.word == "S*" and plan.duration == 0.0 and plan.tracking_time == math.inf
        assert plan.position(1.0) == pytest.approx(pursuer, abs=0.0)
    value = game_values([pursuer] * len(evaders), evaders, corner_angle=corner_angle)
    assert value.pursuer_wins.all() and (value.terminal == "star").all()
