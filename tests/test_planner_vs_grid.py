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


# The grid's paths are real paths checked at their nodes, so its value is a lower bound up to the
# interpolation of its deadline table between directions (below 1e-4 of |e0| / v_e, see
# grid_value) and a second-order effect along edges. The planner's paths are real too, so:
#   grid - BELOW * |e0| / v_e - 1e-9  <=  planner  <=  grid + grid.error.
BELOW = 1e-4


def agree(plan_value: float, grid, evader, evader_speed: float) -> bool:
    """One-sided: never worse than the grid's path, never better than the grid's upper bound."""
    if math.isinf(plan_value) or math.isinf(grid.tracking_time):
        return math.isinf(plan_value) and math.isinf(grid.tracking_time)
    below = BELOW * math.hypot(*evader) / evader_speed + 1e-9
    return grid.tracking_time - below <= plan_value <= grid.tracking_time + grid.error


@pytest.mark.parametrize(("name", "pursuer", "evader", "game"), CASES, ids=[c[0] for c in CASES])
def test_planner_matches_grid(name, pursuer, evader, game):
    plan = plan_pursuit(pursuer, evader, **game)
    grid = grid_tracking_time(pursuer, evader, resolution=160, **game)
    assert plan.pursuer_wins == grid.pursuer_wins, (name, plan.word, grid)
    ve = game.get("evader_speed", 0.6)
    assert agree(plan.tracking_time, grid, evader, ve), (name, plan.word, plan.tracking_time, grid)


REGIONS = ("star", "own", "other", "edge", "corner")


def reflect(q, alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    return (c * q[0] + s * q[1], s * q[0] - c * q[1])


def random_game(rng: np.random.Generator, region: str):
    """A start at a corner angle in [0.3, 2.9] and a speed ratio in [0.2, 1.6], the pursuer above
    or below the corner, the evader in `region`: in S*, in the pursuer's component, in the other
    one, within 0.05 rad of an obstacle edge, or within 0.3 of the corner. Half of the pursuers
    start on or just ahead of the evader's first bar out of the obstacle, where the words that
    ride it occur."""
    alpha = rng.uniform(0.3, 2.9)
    vp = rng.uniform(0.5, 2.0)
    ve = vp * rng.uniform(0.2, 1.6)
    lower = (alpha - math.pi, 0.0)  # the canonical pursuer's component; mirrored below
    fe = {
        "star": lambda: rng.uniform(0.0, alpha),
        "own": lambda: rng.uniform(*lower),
        "other": lambda: rng.uniform(alpha, math.pi),
        "edge": lambda: rng.choice(
            [alpha - math.pi + 0.05 * rng.random(), math.pi - 0.05 * rng.random()]
        ),
        "corner": lambda: rng.uniform(alpha - math.pi, math.pi),
    }[region]()
    re = rng.uniform(0.05, 0.3) if region == "corner" else rng.uniform(0.5, 4.0)
    bar = max(fe - math.pi, lower[0])  # the first bar out of the obstacle
    if rng.random() < 0.5:
        ahead = 1e-9 if rng.random() < 0.3 else rng.uniform(0.0, 0.1)
        fp, rp = min(bar + ahead, -1e-3), re * vp / ve * rng.uniform(0.3, 1.2)
    else:
        fp, rp = rng.uniform(*lower), rng.uniform(0.5, 6.0)
    p = (rp * math.cos(fp), rp * math.sin(fp))
    e = (re * math.cos(fe), re * math.sin(fe))
    if rng.random() < 0.5:  # the pursuer above the corner
        p, e = reflect(p, alpha), reflect(e, alpha)
    return p, e, {"corner_angle": alpha, "pursuer_speed": vp, "evader_speed": ve}


def scan(n: int, seed: int, resolution: int):
    """Planner and grid on `n` visible starts outside S*, spread over REGIONS, a third of them
    riding the bar; starts the grid cannot decide (its error inf) are left out."""
    rng = np.random.default_rng(seed)
    rows = []
    tries = 0
    while len(rows) < n:
        tries += 1
        p, e, game = random_game(rng, REGIONS[tries % len(REGIONS)])
        plan = plan_pursuit(p, e, **game)
        if plan.terminal == "hidden" or plan.word == "S*":
            continue
        if len(rows) % 3 == 0 and "C" not in plan.word:
            continue  # a third of the starts ride the bar, where the values are hardest
        grid = grid_tracking_time(p, e, resolution=resolution, **game)
        if math.isinf(grid.error) and not math.isinf(grid.tracking_time):
            continue  # a start on the win/lose border: the grid itself cannot tell
        rows.append((p, e, game, plan, grid))
    return rows


def test_planner_matches_grid_on_random_starts():
    """The fast subset of the scan (the full one: `python tests/test_planner_vs_grid.py`)."""
    rows = scan(15, seed=11, resolution=80)
    for p, e, game, plan, grid in rows:
        assert plan.pursuer_wins == grid.pursuer_wins, (p, e, game, plan.word, grid)
        assert agree(plan.tracking_time, grid, e, game["evader_speed"]), (
            p,
            e,
            game,
            plan.word,
            grid,
        )
    kinds = {(plan.word, plan.terminal) for *_, plan, _ in rows}
    assert {plan.terminal for *_, plan, _ in rows} == {"bar", "corner", "star"}, kinds
    assert any("C" in word for word, _ in kinds), kinds


@pytest.mark.slow
def test_planner_matches_grid_on_the_full_scan():
    for p, e, game, plan, grid in scan(60, seed=12, resolution=120):
        assert plan.pursuer_wins == grid.pursuer_wins, (p, e, game, plan.word, grid)
        assert agree(plan.tracking_time, grid, e, game["evader_speed"]), (
            p,
            e,
            game,
            plan.word,
            grid,
        )


def main() -> None:
    """Print the scan's figures (for docs/planner.md): python tests/test_planner_vs_grid.py [N]."""
    import sys
    from collections import Counter

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    rows = scan(n, seed=12, resolution=120)
    kinds = Counter((plan.word, plan.terminal) for *_, plan, _ in rows)
    winners = sum(plan.pursuer_wins == grid.pursuer_wins for *_, plan, grid in rows)
    finite = [(plan, grid, e, g) for _, e, g, plan, grid in rows if not plan.pursuer_wins]
    rel = np.array(
        [
            (plan.tracking_time - grid.tracking_time) / grid.tracking_time
            for plan, grid, *_ in finite
            if grid.tracking_time > 0
        ]
    )
    err = np.array(
        [grid.error / grid.tracking_time for plan, grid, *_ in finite if grid.tracking_time > 0]
    )
    ok = sum(agree(plan.tracking_time, grid, e, g["evader_speed"]) for plan, grid, e, g in finite)
    print(f"{len(rows)} starts, corner angles 0.3-2.9, v_e / v_p 0.2-1.6: {dict(kinds)}")
    print(f"same winner on {winners} / {len(rows)}")
    print(f"evader wins on {len(finite)}: within the one-sided bounds on {ok}")
    low, mid, high = rel.min(), np.median(rel), rel.max()
    print(f"(planner - grid) / grid: min {low:.2e}, median {mid:.2e}, max {high:.2e}")
    print(f"grid's error estimate / value: median {np.median(err):.2e}, max {err.max():.2e}")


if __name__ == "__main__":
    main()
