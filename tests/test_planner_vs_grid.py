"""The analytic planner's t_f* against the independent grid oracle (tests/grid_value.py).

The grid computes the value from the definition alone (visibility of the evader's geodesic disc,
a safe-reachability search for the pursuer); it shares no code or formula with `policies`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from grid_value import grid_tracking_time

from policies import plan_pursuit


def polar(r: float, angle_deg: float) -> tuple[float, float]:
    a = math.radians(angle_deg)
    return (r * math.cos(a), r * math.sin(a))


# (case, pursuer, evader, game parameters): every case the planner distinguishes.
CASES = [
    ("Alg. 1, direct ST (eq. 39 regime)", (8.0, -1.0), (-1.0, 0.3), {}),
    ("Alg. 1, ST-C-ST", (1.66, -2.85), (-1.0, math.sqrt(3)), {}),
    ("Alg. 1, C-ST from the bar", polar(3.2, -60 + 1e-6), polar(2, 120), {}),
    ("Alg. 1, capture region (wins)", polar(3.0, -60 + 1e-6), polar(2, 120), {}),
    ("Alg. 1, far ST", (6.0, -5.0), (-1.0, math.sqrt(3)), {}),
    ("Alg. 1, ST to S*", (4.0, -1.0), (-1.0, math.sqrt(3)), {}),
    ("Alg. 1 line 3, corner escape", polar(3, 150), polar(1, 120), {"evader_speed": 1.2}),
    ("Alg. 2, caught on the bar", (0.143, -5.878), (1.369, 1.746), {}),
    ("Alg. 2, l_T: corner escape", (-5.718, 0.070), (0.849, 2.673), {}),
    ("evader in S*", (3.575, -4.707), (0.430, -0.278), {}),
    ("evader in S*, pursuer slower", (1.0, -3.0), (1.0, 2.0), {"pursuer_speed": 0.3}),
    ("evader in the pursuer's component", (3.089, -3.219), (0.022, -2.275), {"evader_speed": 1.5}),
    ("pursuer above: mirrored ST-C-ST", (-5.611, 1.427), (3.325, -0.746), {}),
    ("pursuer above, slow", (-3.0, 1.0), polar(2, math.degrees(-0.17)), {"pursuer_speed": 0.5}),
    ("next to S*, too late", (-3.914, 2.288), (1.326, 1.923), {}),
    ("faster evader", (4.0, -2.0), (-1.0, 1.0), {"evader_speed": 1.5}),
    (
        "fast evader rides the bar",
        (0.77455, -1.38885),
        (-1.19314, 2.45943),
        {"pursuer_speed": 0.60516, "evader_speed": 1.06811},
    ),
    ("sharp corner", (4.307, -3.181), (1.339, 0.513), {"corner_angle": 0.352}),
    (
        "blunt corner",
        (3.074, -1.335),
        (-0.525, 0.329),
        {"corner_angle": 2.45, "evader_speed": 1.167},
    ),
    (
        "blunt corner, faster evader",
        (-3.414, 3.327),
        (1.405, -0.758),
        {"corner_angle": 1.943, "evader_speed": 1.513},
    ),
    (
        "corner angle 2.2",
        polar(2.5, math.degrees(-0.9)),
        polar(1.8, math.degrees(2.2)),
        {"corner_angle": 2.2, "pursuer_speed": 0.7},
    ),
]


def agree(plan_value: float, grid) -> bool:
    if math.isinf(plan_value) or math.isinf(grid.tracking_time):
        return math.isinf(plan_value) and math.isinf(grid.tracking_time)
    # The grid's paths are real paths, so it converges from below; allow its stated error (a
    # careful estimate, not a bound) three times over.
    return abs(plan_value - grid.tracking_time) <= 3.0 * grid.error + 1e-9


@pytest.mark.parametrize(("name", "pursuer", "evader", "game"), CASES, ids=[c[0] for c in CASES])
def test_planner_matches_grid(name, pursuer, evader, game):
    plan = plan_pursuit(pursuer, evader, **game)
    grid = grid_tracking_time(pursuer, evader, resolution=160, **game)
    assert plan.pursuer_wins == grid.pursuer_wins, (name, plan.word, grid)
    assert agree(plan.tracking_time, grid), (name, plan.word, plan.tracking_time, grid)


def test_planner_matches_grid_on_random_starts():
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 16:
        alpha = float(rng.choice([math.pi / 2, rng.uniform(0.3, 2.9)]))
        ve = float(rng.choice([0.6, rng.uniform(0.3, 1.6)]))
        fp, fe = rng.uniform(alpha - math.pi, math.pi, 2)
        if 0 <= fp <= alpha:
            continue
        p = polar(rng.uniform(0.5, 6), math.degrees(fp))
        e = polar(rng.uniform(0.5, 5), math.degrees(fe))
        plan = plan_pursuit(p, e, corner_angle=alpha, evader_speed=ve)
        # Keep the starts that are not decided at once; few wins, where both sides agree easily.
        if plan.terminal == "hidden" or (plan.pursuer_wins and rng.uniform() < 0.7):
            continue
        grid = grid_tracking_time(p, e, corner_angle=alpha, evader_speed=ve, resolution=120)
        if math.isinf(grid.error) and not math.isinf(grid.tracking_time):
            continue  # a start on the win/lose border: the grid itself cannot tell
        checked += 1
        assert plan.pursuer_wins == grid.pursuer_wins, (p, e, alpha, ve, plan.word, grid)
        assert agree(plan.tracking_time, grid), (p, e, alpha, ve, plan.word, grid)
