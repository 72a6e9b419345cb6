"""The spiral module's pieces against brute force: a straight leg's least lead over the bar
(`line_margin`), what the planner decides from it on starts that graze the bar, and the spiral
table's riding estimate against an exact ride.

`line_margin` refines its least sample with a parabola through three points; a wrong parabola
(`(f0 + f2) ** 2` for `(f0 - f2) ** 2`) goes unnoticed by the planner's other tests, while it makes
the planner reject the best straight leg on some 0.15 % of random starts. The check
here is independent of the product's sampling: legs built to graze the bar at a known interior
point, their lead sampled densely with its own unwrapped polar angle, and the tolerance set by
the dense grid's own error bound plus the refinement's stated third-order error, both from the
leg's derivatives.
"""

from __future__ import annotations

import numpy as np
import pytest

from policies import plan_pursuit
from policies.spirals import (
    FEASIBILITY_TOL,
    N_LINE_SAMPLES,
    REFINE_LEAD,
    REFINE_POINTS,
    leave_leg,
    line_margin,
    ride_spiral,
    spiral_family,
)

DENSE = 200_001  # points of the brute-force lead along each leg
COARSE = 1_001  # points along the leg where its derivatives are estimated
TIMES = 4_001  # points along a straight leg where the brute-force ST looks for its end
# Least leads built into the legs: behind the bar by far less than a sample spacing would show,
# just at it, and ahead of it up to well inside REFINE_LEAD.
OFFSETS = (-1e-5, -1e-7, 0.0, 1e-7, 1e-5, 1e-4, 1e-3, 4e-3)


def _grazing_legs(
    rng: np.random.Generator, count: int, where: tuple[float, float] = (0.3, 0.7)
) -> list[tuple[float, ...]]:
    """Unit-speed legs (x0, y0, ux, uy, tau0, duration, base, offset) whose lead over the bar
    has a local least value `offset` (cycling through OFFSETS) at a point drawn from `where`
    (fractions of the leg: inside it by default, beyond its ends otherwise).

    Built backwards from the grazing point: at bar angle theta_m (tau_m = sin theta_m) and radius
    r, a unit-speed mover turns with the bar, 1 / cos(theta_m), when its tangential speed is
    r / cos(theta_m); heading inwards with the rest of its speed, its lead there is a local
    minimum (zero). Turning the whole leg about the corner by `offset` adds `offset` to its lead.
    """
    legs: list[tuple[float, ...]] = []
    while len(legs) < count:
        theta_m = rng.uniform(0.15, 1.2)
        r = rng.uniform(0.15, 0.9) * np.cos(theta_m)
        duration = rng.uniform(0.15, 0.6)
        s_m = rng.uniform(*where) * duration
        tau0 = np.sin(theta_m) - s_m
        if min(tau0, tau0 + s_m) < 0.0 or max(tau0 + duration, tau0 + s_m) >= 0.99:
            continue
        tangential = r / np.cos(theta_m)
        heading = theta_m + np.arctan2(tangential, -np.sqrt(1.0 - tangential**2))
        offset = OFFSETS[len(legs) % len(OFFSETS)]
        ux, uy = np.cos(heading + offset), np.sin(heading + offset)
        x0 = r * np.cos(theta_m + offset) - ux * s_m
        y0 = r * np.sin(theta_m + offset) - uy * s_m
        legs.append((x0, y0, ux, uy, tau0, duration, np.arctan2(y0, x0), offset))
    return legs


def _lead(x0: float, y0: float, ux: float, uy: float, tau0: float, s: np.ndarray) -> np.ndarray:
    """Lead over the bar at the increasing points `s` along the leg: the polar angle, unwrapped
    along the leg, less the bar's angle asin(tau)."""
    return np.unwrap(np.arctan2(y0 + uy * s, x0 + ux * s)) - np.arcsin(tau0 + s)


def _dense_least_lead(
    x0: float, y0: float, ux: float, uy: float, tau0: float, duration: float
) -> tuple[float, float, float, float]:
    """Least lead over the whole leg on a dense grid.

    Returns (value, where along the leg as a fraction, the grid's error bound
    max|lead''| h^2 / 8, a bound on |lead'''|). The derivatives are differences on a coarser grid,
    where rounding (1e-16 / step^3) stays far below them; doubled, since a difference is an
    average of the derivative over a few steps, not its maximum.
    """
    s = np.linspace(0.0, duration, DENSE)
    lead = _lead(x0, y0, ux, uy, tau0, s)
    k = int(np.argmin(lead))
    coarse = np.linspace(0.0, duration, COARSE)
    step = coarse[1] - coarse[0]
    on_coarse = _lead(x0, y0, ux, uy, tau0, coarse)
    second = 2.0 * np.abs(np.diff(on_coarse, 2)).max() / step**2
    third = 2.0 * np.abs(np.diff(on_coarse, 3)).max() / step**3
    return float(lead[k]), k / (DENSE - 1), second * (s[1] - s[0]) ** 2 / 8.0, third


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_least_lead_of_a_grazing_leg_matches_a_dense_brute_force(seed: int) -> None:
    checked = decided = 0
    for x0, y0, ux, uy, tau0, duration, base, offset in _grazing_legs(
        np.random.default_rng(seed), 48
    ):
        least, where, grid_error, third = _dense_least_lead(x0, y0, ux, uy, tau0, duration)
        if not 0.2 < where < 0.8:
            continue  # the leg is further behind the bar at one of its ends
        assert least == pytest.approx(offset, abs=grid_error + 1e-12)  # the construction
        margin = float(line_margin(x0, y0, ux, uy, tau0, duration, base))
        sampled = float(line_margin(x0, y0, ux, uy, tau0, duration, base, refine=False))
        # Error of the least value of a parabola through three points spaced h around a
        # minimum: |lead'''| h^3 / 16 (its cubic term's worst offset), h the refinement's
        # spacing (two sample spacings over REFINE_POINTS - 1 intervals).
        h = 2.0 * duration / (N_LINE_SAMPLES + 1) / (REFINE_POINTS - 1)
        tolerance = grid_error + third * h**3 / 16.0 + 1e-12
        # Never above the least sample, never below the true least lead.
        assert least - tolerance <= margin <= sampled
        if -FEASIBILITY_TOL <= sampled < REFINE_LEAD:
            # Refined: the true least lead, which the samples miss by up to ~1e-4 here.
            assert margin == pytest.approx(least, abs=tolerance), (seed, offset, where)
        else:
            # Already behind the bar at a sample: refused without refinement.
            assert margin < -FEASIBILITY_TOL
        # What the planner decides from it (where the tolerance leaves no doubt): a leg that
        # dips behind the bar between samples is refused, one that stays ahead is kept.
        if abs(least + FEASIBILITY_TOL) > tolerance:
            assert (margin >= -FEASIBILITY_TOL) == (least >= -FEASIBILITY_TOL)
            decided += 1
        checked += 1
    assert checked >= 30 and decided >= 20


@pytest.mark.parametrize("where", [(-0.3, -0.01), (1.01, 1.3)], ids=["before", "after"])
def test_least_lead_at_an_end_of_the_leg_is_not_extrapolated_past_it(where) -> None:
    """Legs whose lead falls all the way to one end: the refinement's window then reaches the
    leg's end, and the parabola through its last points has its vertex beyond the leg, which must
    not be taken for the leg's least lead."""
    checked = 0
    for x0, y0, ux, uy, tau0, duration, base, _ in _grazing_legs(
        np.random.default_rng(4), 48, where
    ):
        least, at, grid_error, third = _dense_least_lead(x0, y0, ux, uy, tau0, duration)
        margin = float(line_margin(x0, y0, ux, uy, tau0, duration, base))
        sampled = float(line_margin(x0, y0, ux, uy, tau0, duration, base, refine=False))
        if at not in (0.0, 1.0) or not -FEASIBILITY_TOL <= sampled < REFINE_LEAD:
            continue  # the lead turns back inside the leg, or no refinement is made
        h = 2.0 * duration / (N_LINE_SAMPLES + 1) / (REFINE_POINTS - 1)
        assert least - grid_error - third * h**3 / 16.0 - 1e-12 <= margin <= sampled
        checked += 1
    assert checked >= 20


def _best_straight_leg(
    pursuer: tuple[float, float],
    evader: tuple[float, float],
    corner_angle: float,
    evader_speed: float,
) -> float:
    """Brute force: the longest time (seconds) a full-speed straight leg from `pursuer` keeps
    the evader's reachable set in view, over headings zoomed in on the best four times.

    In view while the pursuer's polar angle stays ahead of the evader's bar,
    phi_e - pi + asin(v_e t / R_e), and out of the obstacle, until R_e / v_e (the paper's
    reduction; pursuer speed 1), after reflecting a pursuer above S* across its bisector. Each
    heading's leg ends at the first of TIMES points where it falls behind or enters the obstacle,
    that time then bisected.
    """
    low = corner_angle - np.pi
    px, py, ex, ey = (*pursuer, *evader)
    if low + np.mod(np.arctan2(py, px) - low, 2 * np.pi) > corner_angle:
        c, s = np.cos(corner_angle), np.sin(corner_angle)
        px, py, ex, ey = c * px + s * py, s * px - c * py, c * ex + s * ey, s * ex - c * ey
    phi_e = low + np.mod(np.arctan2(ey, ex) - low, 2 * np.pi)
    deadline = np.hypot(ex, ey) / evader_speed
    phi_p0 = low + np.mod(np.arctan2(py, px) - low, 2 * np.pi)

    def ahead(heading: np.ndarray, t: np.ndarray) -> np.ndarray:
        x, y = px + np.cos(heading) * t, py + np.sin(heading) * t
        # Unwrapped from the start's angle: legs turn less than pi about the corner.
        c0, s0 = np.cos(phi_p0), np.sin(phi_p0)
        phi = phi_p0 + np.arctan2(c0 * y - s0 * x, c0 * x + s0 * y)
        bar = phi_e - np.pi + np.arcsin(np.minimum(evader_speed * t / np.hypot(ex, ey), 1.0))
        return (phi >= bar) & (phi >= low)

    def run_time(heading: np.ndarray) -> np.ndarray:
        t = np.linspace(0.0, deadline, TIMES)
        ok = ahead(heading[:, None], t[None, :])
        first = np.where(ok.all(axis=1), TIMES, np.argmin(ok, axis=1))
        lo, hi = t[np.maximum(first - 1, 0)], t[np.minimum(first, TIMES - 1)]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            good = ahead(heading, mid)
            lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
        return np.where(first == TIMES, deadline, lo)

    headings = np.linspace(-np.pi, np.pi, 721)
    for _ in range(4):
        times = run_time(headings)
        best = headings[int(np.argmax(times))]
        step = headings[1] - headings[0]
        headings = np.linspace(best - step, best + step, 201)
    return float(run_time(headings).max())


# Starts (corner angle, v_e / v_p, pursuer, evader) whose best straight leg comes within 1e-2 rad
# of the bar halfway: a wrong refinement parabola takes it for crossing there and rides a spiral
# instead, for a value lower by 1e-5 to 1e-3 of it (found among random starts of
# benchmarks/bench_planner.py's kinds). Several corner angles and speed ratios, pursuers below
# and above the corner.
GRAZING_STARTS = [
    (np.pi / 2, 1.0, (-1.939, 0.466), (1.838, -0.289)),
    (0.4, 1.0, (0.228, 2.044), (-0.081, -1.925)),
    (0.4, 1.5, (-1.581, 0.928), (2.318, -1.069)),
    (0.7, 1.0, (-1.986, -2.479), (2.012, 2.201)),
    (np.pi / 2, 1.5, (0.41, -1.288), (-0.453, 1.849)),
    (0.4, 0.3, (-3.318, -5.184), (1.072, 1.34)),
    (2 * np.pi / 3, 1.0, (0.457, -0.468), (-0.416, 0.463)),
    (0.7, 0.6, (-3.794, 5.571), (2.425, -2.878)),
    (np.pi / 2, 0.6, (-2.256, 0.449), (1.296, 0.07)),
]


@pytest.mark.parametrize(("corner_angle", "ratio", "pursuer", "evader"), GRAZING_STARTS)
def test_a_straight_leg_that_grazes_the_bar_is_the_plan(corner_angle, ratio, pursuer, evader):
    """The value is at least the best straight leg's (a brute force over headings: some plan
    does that well), and where the plan is that straight leg, no more. 1e-8 is 1,000 times under
    the smallest loss a wrong parabola causes on these starts, and far over the brute force's
    own error (headings 1e-10 rad apart, the leg's end bisected to rounding)."""
    best = _best_straight_leg(pursuer, evader, corner_angle, ratio)
    plan = plan_pursuit(pursuer, evader, corner_angle=corner_angle, evader_speed=ratio)
    assert plan.tracking_time >= best * (1.0 - 1e-8)
    assert plan.word == "ST" and plan.terminal == "bar"
    assert plan.tracking_time == pytest.approx(best, rel=1e-8)


def test_the_tables_riding_estimate_is_the_exact_rides_value() -> None:
    """What riding on from a bar point is worth, read from the tabulated family (`value_at` of
    its `label`), against the spiral ridden exactly from that point (`ride_spiral`) and left on
    its best feasible terminal leg (eq. (18), `leave_leg`). The planner trusts the table to about
    1e-5 (RIDE_MARGIN is 1e-3); 1e-4 is six times the largest error seen here. Rides that reach
    the corner win (the table then says 1) and are left out."""
    family = spiral_family()
    rng = np.random.default_rng(5)
    checked = 0
    while checked < 40:
        theta = rng.uniform(0.05, 1.3)
        rho = rng.uniform(0.05, 0.95) * np.cos(theta)
        nodes, radii, to_corner = ride_spiral(theta, rho, 256)
        if to_corner:
            continue
        tau_end, _, feasible = leave_leg(nodes, radii)
        exact = tau_end[feasible].max() if feasible.any() else np.sin(nodes[-1])
        estimate = family.value_at(np.array(theta), family.label(np.array(theta), np.array(rho)))
        assert float(estimate) == pytest.approx(exact, abs=1e-4), (theta, rho)
        checked += 1
