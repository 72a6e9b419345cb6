"""Tests of the grid oracle in grid_value.py against answers derived here by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from grid_value import GridValue, deadline, exact_deadline, grid_tracking_time, main
from scipy.integrate import solve_ivp

HALF_PI = math.pi / 2


def polar(radius: float, angle: float) -> tuple[float, float]:
    return (radius * math.cos(angle), radius * math.sin(angle))


def straight_line_time(
    pursuer: tuple[float, float], evader: tuple[float, float], vp: float, ve: float
) -> tuple[float, bool]:
    """The paper's eq. (39) and whether it applies (alpha = pi/2, e0 in quadrant II,
    p0 in quadrant IV): v_p / R_p <= (v_e / R_e) cos(dphi0) and t < |y_e| / v_e."""
    rp, re = math.hypot(*pursuer), math.hypot(*evader)
    dphi0 = math.pi - math.atan2(evader[1], evader[0]) + math.atan2(pursuer[1], pursuer[0])
    t = (
        re
        * rp
        * math.sin(dphi0)
        / math.sqrt(rp**2 * ve**2 + re**2 * vp**2 - 2 * re * rp * ve * vp * math.cos(dphi0))
    )
    valid = dphi0 > 0 and vp / rp <= ve / re * math.cos(dphi0) and t < abs(evader[1]) / ve
    return t, valid


def straight_line_cases(count: int, seed: int) -> list[tuple]:
    """Random configurations where eq. (39) is the value."""
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < count:
        e0 = polar(rng.uniform(0.5, 3.0), rng.uniform(HALF_PI + 0.05, math.pi - 0.05))
        p0 = polar(rng.uniform(1.0, 6.0), rng.uniform(-HALF_PI + 0.05, -0.05))
        vp, ve = rng.uniform(0.2, 1.5), rng.uniform(0.2, 1.0)
        t, valid = straight_line_time(p0, e0, vp, ve)
        if valid:
            cases.append((p0, e0, vp, ve, t))
    return cases


def test_pursuer_in_star_region_wins() -> None:
    for alpha, p0 in ((HALF_PI, (2.0, 1.0)), (2.5, polar(1.5, 2.4)), (0.4, polar(3.0, 0.2))):
        result = grid_tracking_time(p0, polar(1.0, alpha + 0.3), corner_angle=alpha)
        assert result.pursuer_wins and math.isinf(result.tracking_time)
        assert result.error == 0.0


def test_slow_pursuer_next_to_the_bar_loses_when_the_disc_reaches_its_shadow() -> None:
    # The shadow of p0 is bounded by the ray from O away from p0; the disc first
    # touches it at the distance |p0 x e0| / |p0| from e0 (the foot lies on the ray
    # because p0 . e0 < 0), so S(p0) = |x_p y_e - y_p x_e| / (|p0| v_e).
    p0, e0, ve = (2.0, -3.5), (-1.0, 2.0), 0.6
    shadow_time = abs(p0[0] * e0[1] - p0[1] * e0[0]) / (math.hypot(*p0) * ve)
    result = grid_tracking_time(p0, e0, pursuer_speed=0.01, evader_speed=ve)
    assert not result.pursuer_wins
    assert shadow_time - 1e-9 <= result.tracking_time <= shadow_time * 1.02


def test_pursuer_next_to_the_star_region_wins_straight_away() -> None:
    # S* is 0.2 above p0 while the bar needs far longer to sweep there.
    result = grid_tracking_time((3.0, -0.2), (-1.0, 2.0), pursuer_speed=1.0)
    assert result.pursuer_wins and result.error == 0.0
    assert result.wait_point[1] == pytest.approx(0.0, abs=1e-9)
    assert result.arrival_time == pytest.approx(0.2, rel=0.01)


@pytest.mark.parametrize("case", straight_line_cases(8, seed=3))
def test_matches_the_straight_line_value_of_eq_39(case: tuple) -> None:
    p0, e0, vp, ve, expected = case
    result = grid_tracking_time(p0, e0, pursuer_speed=vp, evader_speed=ve)
    assert not result.pursuer_wins
    assert abs(result.tracking_time - expected) <= result.error
    assert result.error <= 0.01 * expected  # accurate enough to tell planners apart
    assert result.tracking_time <= expected + 1e-6  # grid paths are real paths


def closed_form_deadline(
    points: np.ndarray, evader: tuple[float, float], alpha: float, ve: float
) -> np.ndarray:
    """R_e sin(clip(delta, 0, pi/2)) / v_e, delta being the free-side angle from e0's
    direction to the ray from O pointing away from x; x outside S*."""
    theta = np.arctan2(points[:, 1], points[:, 0])
    phi_e = math.atan2(evader[1], evader[0])
    lower = theta < 0.0  # angles in (alpha - pi, 0); the others lie in (alpha, pi)
    delta = np.where(lower, theta + math.pi - phi_e, phi_e - (theta - math.pi))
    return math.hypot(*evader) * np.sin(np.clip(delta, 0.0, HALF_PI)) / ve


def test_brute_force_deadline_matches_the_closed_form() -> None:
    rng = np.random.default_rng(5)
    for _ in range(12):
        alpha = rng.choice([HALF_PI, rng.uniform(0.3, 2.9)])
        evader = polar(rng.uniform(0.3, 3.0), rng.uniform(alpha - math.pi, math.pi))
        ve = rng.uniform(0.3, 1.5)
        upper = rng.random(3000) < 0.5
        theta = np.where(
            upper, rng.uniform(alpha, math.pi, 3000), rng.uniform(alpha - math.pi, 0.0, 3000)
        )
        points = np.column_stack([np.cos(theta), np.sin(theta)]) * rng.uniform(0.05, 5, (3000, 1))
        got = deadline(points, evader, corner_angle=alpha, evader_speed=ve)
        want = closed_form_deadline(points, evader, alpha, ve)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-4 * math.hypot(*evader) / ve)
        star = polar(1.0, rng.uniform(0.0, alpha))
        assert np.isinf(deadline(np.array(star), evader, corner_angle=alpha, evader_speed=ve))


@pytest.mark.parametrize(
    ("p0", "e0", "alpha", "vp", "ve"),
    [
        (polar(4.0, -0.52), polar(1.414, 2.356), HALF_PI, 1.0, 0.6),  # eq. (39) holds
        ((0.7746, -1.3888), (-1.1931, 2.4594), HALF_PI, 0.605, 1.068),  # rides the bar
        (polar(2.5, -0.9), polar(1.8, 2.2), 2.2, 0.7, 0.6),
    ],
)
def test_doubling_the_resolution_stays_within_the_stated_error(
    p0: tuple[float, float], e0: tuple[float, float], alpha: float, vp: float, ve: float
) -> None:
    kwargs = {"corner_angle": alpha, "pursuer_speed": vp, "evader_speed": ve}
    coarse = grid_tracking_time(p0, e0, resolution=100, **kwargs)
    fine = grid_tracking_time(p0, e0, resolution=200, **kwargs)
    assert not coarse.pursuer_wins and not fine.pursuer_wins
    assert abs(fine.tracking_time - coarse.tracking_time) <= coarse.error
    assert fine.error <= 0.02 * fine.tracking_time


def rides_the_bar_into_the_star_region(
    start_radius: float, evader: tuple[float, float], vp: float, ve: float
) -> bool:
    """Whether a pursuer starting on the bar l_0 can turn with it until it reaches S*.

    On the bar the pursuer turns at the bar's rate omega(t) = v_e / sqrt(R_e^2 -
    v_e^2 t^2) and closes in at dr/dt = -sqrt(v_p^2 - omega^2 r^2) (the spiral of eq.
    (14)) until omega r = v_p (the boundary of the usable part) or the bar reaches S*
    at T = |y_e| / v_e (alpha = pi/2, e0 in quadrant II).
    """
    re, horizon = math.hypot(*evader), abs(evader[1]) / ve

    def omega(t: float) -> float:
        return ve / math.sqrt(re**2 - (ve * t) ** 2)

    def spiral(t: float, r: np.ndarray) -> list[float]:
        return [-math.sqrt(max(vp**2 - (omega(t) * r[0]) ** 2, 0.0))]

    def usable_part(t: float, r: np.ndarray) -> float:
        return vp - omega(t) * r[0]

    usable_part.terminal = True  # stop the integration at the usable part
    run = solve_ivp(spiral, (0.0, horizon), [start_radius], events=usable_part, rtol=1e-10)
    return run.status == 0


def test_start_on_the_bar_wins_exactly_inside_the_capture_region() -> None:
    # Section V-B: from the bar the pursuer can only turn with it, so it wins iff
    # that spiral reaches S* before leaving the usable part.
    e0, vp, ve = (-1.0, 1.0), 1.0, 0.6
    lo, hi = 1.0, 2.35  # the spiral from radius 1 reaches S*, the one from 2.35 does not
    assert rides_the_bar_into_the_star_region(lo, e0, vp, ve)
    assert not rides_the_bar_into_the_star_region(hi, e0, vp, ve)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rides_the_bar_into_the_star_region(mid, e0, vp, ve) else (lo, mid)
    bar = -math.pi / 4  # l_0 points away from e0
    inside = grid_tracking_time(polar(0.97 * lo, bar), e0, pursuer_speed=vp, evader_speed=ve)
    outside = grid_tracking_time(polar(1.03 * lo, bar), e0, pursuer_speed=vp, evader_speed=ve)
    assert inside.pursuer_wins and inside.error == 0.0
    assert not outside.pursuer_wins and math.isfinite(outside.error)


def test_corner_escape_of_a_faster_evader() -> None:
    # Both start in quadrant II; S* is ~2.6 away while the evader reaches the corner,
    # and then breaks sight along the hidden edge, after R_e / v_e.
    result = grid_tracking_time(
        polar(3.0, math.radians(150)), polar(1.0, math.radians(120)), evader_speed=1.2
    )
    assert not result.pursuer_wins
    assert result.tracking_time == pytest.approx(1.0 / 1.2, abs=max(result.error, 1e-9))
    assert result.error < 0.005


def test_mirror_image_across_the_obstacle_bisector_has_the_same_value() -> None:
    # Reflection across the line at angle pi + alpha/2 maps the obstacle and S* to
    # themselves and swaps the two free components, which the oracle treats apart.
    alpha = 1.2

    def mirror(point: tuple[float, float]) -> tuple[float, float]:
        radius, angle = math.hypot(*point), math.atan2(point[1], point[0])
        return polar(radius, 2 * math.pi + alpha - angle)

    p0, e0 = polar(3.0, -0.9), polar(1.5, 2.4)
    result = grid_tracking_time(p0, e0, corner_angle=alpha, pursuer_speed=0.5)
    image = grid_tracking_time(mirror(p0), mirror(e0), corner_angle=alpha, pursuer_speed=0.5)
    assert not result.pursuer_wins
    assert abs(result.tracking_time - image.tracking_time) <= result.error + image.error


def test_hidden_evader_gives_zero_tracking_time() -> None:
    # The segment from (2, -3) to (-2, 2) crosses x = 0 at y = -0.5 and then runs
    # through the third quadrant, the obstacle.
    for p0, e0 in (((2.0, -3.0), (-2.0, 2.0)), ((-3.0, 2.0), (2.0, -2.0))):
        result = grid_tracking_time(p0, e0)
        assert result.tracking_time == 0.0 and not result.pursuer_wins and result.error == 0.0


@pytest.mark.parametrize(
    ("p0", "e0", "alpha", "vp", "ve"),
    [
        ((-0.5, -3.0), (-3.0, 0.5), HALF_PI, 1.0, 0.6),  # pursuer inside the obstacle
        ((2.0, -3.0), (-1.0, -1.0), HALF_PI, 1.0, 0.6),  # evader inside the obstacle
        ((2.0, -3.0), (-1.0, 1.0), math.pi, 1.0, 0.6),
        ((2.0, -3.0), (-1.0, 1.0), HALF_PI, 0.0, 0.6),
    ],
)
def test_rejects_configurations_outside_the_game(
    p0: tuple[float, float], e0: tuple[float, float], alpha: float, vp: float, ve: float
) -> None:
    with pytest.raises(ValueError):
        grid_tracking_time(p0, e0, corner_angle=alpha, pursuer_speed=vp, evader_speed=ve)


def test_cli_prints_the_estimate(capsys: pytest.CaptureFixture[str]) -> None:
    main(["--pursuer", "3", "-0.2", "--evader", "-1", "2", "--resolution", "60"])
    assert "pursuer_wins=True" in capsys.readouterr().out
    assert isinstance(grid_tracking_time((3.0, -0.2), (-1.0, 2.0), resolution=60), GridValue)


@pytest.mark.parametrize(
    ("pursuer", "evader", "evader_speed"),
    [((-3.914, 2.288), (1.326, 1.923), 0.6), ((-4.390, 2.589), (4.197, 2.115), 1.132)],
)
def test_regression_thin_shadow_next_to_the_star_region(pursuer, evader, evader_speed):
    """Next to S* the shadow is thinner than the table step; it once looked empty there, so a
    pursuer that reaches S* only after the evader reaches the corner was said to win. It loses
    at R_e / v_e: the straight run to S* (|x_p| at speed 1) takes longer than that."""
    corner_escape = math.hypot(*evader) / evader_speed
    assert abs(pursuer[0]) > corner_escape
    result = grid_tracking_time(pursuer, evader, evader_speed=evader_speed)
    assert not result.pursuer_wins
    assert result.tracking_time == pytest.approx(corner_escape, abs=result.error + 1e-9)


def test_exact_deadline_is_the_closed_form() -> None:
    """The table-free deadline the planner's tests judge paths by equals the closed form of
    docs/planner.md ("The game in one bar") to rounding, at every angle and on both sides of S*."""
    rng = np.random.default_rng(6)
    for _ in range(12):
        alpha = rng.uniform(0.3, 2.9)
        evader = polar(rng.uniform(0.3, 3.0), rng.uniform(alpha - math.pi, math.pi))
        ve = rng.uniform(0.3, 1.5)
        upper = rng.random(3000) < 0.5
        theta = np.where(
            upper,
            rng.uniform(alpha + 1e-5, math.pi, 3000),
            rng.uniform(alpha - math.pi, -1e-5, 3000),
        )
        points = np.column_stack([np.cos(theta), np.sin(theta)]) * rng.uniform(0.05, 5, (3000, 1))
        got = exact_deadline(points, evader, corner_angle=alpha, evader_speed=ve)
        want = closed_form_deadline(points, evader, alpha, ve)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        inside = polar(rng.uniform(0.1, 3.0), rng.uniform(0.0, alpha))
        assert np.isinf(exact_deadline(np.array(inside), evader, corner_angle=alpha))
