"""The analytic planner against closed forms from the paper and brute-force visibility checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from policies import plan_pursuit, tracking_time
from policies.spirals import integrate_spiral, leave_time, spiral_family
from policies.value import game_values


def polar(r: float, angle_deg: float) -> tuple[float, float]:
    a = math.radians(angle_deg)
    return (r * math.cos(a), r * math.sin(a))


def eq39(p, e, vp=1.0, ve=0.6) -> float:
    """Eq. (39) of the paper, in world coordinates with corner_angle = pi/2."""
    rp, re = math.hypot(*p), math.hypot(*e)
    d = math.pi - math.atan2(e[1], e[0]) + math.atan2(p[1], p[0])
    return (
        re
        * rp
        * math.sin(d)
        / math.sqrt(rp**2 * ve**2 + re**2 * vp**2 - 2 * re * rp * ve * vp * math.cos(d))
    )


def random_st_regime(rng: np.random.Generator, n: int):
    """Starts inside eq. (39)'s validity regime (docs/planner.md, "Eq. (39): where it is and is
    not valid"): v_p/R_p <= (v_e/R_e) cos(dphi0) and t_f < |y_e| / v_e; evader in the second
    quadrant, pursuer in the fourth."""
    out = []
    while len(out) < n:
        e = polar(rng.uniform(0.5, 3.0), rng.uniform(95, 175))
        p = polar(rng.uniform(3.0, 9.0), rng.uniform(-85, -5))
        rp, re = math.hypot(*p), math.hypot(*e)
        d = math.pi - math.atan2(e[1], e[0]) + math.atan2(p[1], p[0])
        if not (0 < d < math.pi / 2 and 1.0 / rp <= 0.6 / re * math.cos(d)):
            continue
        if eq39(p, e) < abs(e[1]) / 0.6:
            out.append((p, e))
    return out


def test_direct_st_matches_eq39_in_its_regime():
    rng = np.random.default_rng(1)
    for p, e in random_st_regime(rng, 40):
        plan = plan_pursuit(p, e)
        assert plan.word == "ST"
        assert plan.terminal == "bar"
        assert plan.tracking_time == pytest.approx(eq39(p, e), rel=1e-7)


def test_eq39_is_wrong_outside_its_regime():
    """Eq. (39) outside its regime (docs/planner.md, "Eq. (39): where it is and is not valid"):
    with R_e = R_p and v_e = v_p it gives cos(dphi0 / 2), which is not the value."""
    p, e = polar(1.0, -30), polar(1.0, 120)
    value = tracking_time(p, e, pursuer_speed=1.0, evader_speed=1.0).tracking_time
    assert eq39(p, e, 1.0, 1.0) == pytest.approx(math.cos(math.radians(30) / 2))
    assert abs(float(value) - eq39(p, e, 1.0, 1.0)) > 1e-2


def test_leave_time_is_eq18_and_solves_unsquared_eq15():
    rng = np.random.default_rng(2)
    for _ in range(50):
        theta1 = rng.uniform(0.05, 1.4)
        rho = rng.uniform(0.05, 0.95) * math.cos(theta1)
        tau1 = math.sin(theta1)
        tau2 = float(leave_time(np.array(theta1), np.array(rho)))
        # eq. (18) in physical units with R_e = 1, v_e = 1, v_p = beta: alpha = beta * rho.
        beta = 1.7
        alpha = beta * rho
        eq18 = (
            tau1 * (beta**2 - alpha**2) / (alpha**2 + beta**2 - 2 * alpha * beta * math.cos(theta1))
        )
        assert tau2 == pytest.approx(eq18, rel=1e-12)
        if tau2 < 1:
            # eq. (15): the leg's length equals the distance to the terminal bar.
            def f(t, rho=rho, theta1=theta1, tau1=tau1):
                return rho * math.sin(math.asin(t) - theta1) - (t - tau1)

            root = brentq(f, tau1 + 1e-9, 1.0, xtol=1e-14) if f(1.0) > 0 else None
            if root is not None:
                assert tau2 == pytest.approx(root, rel=1e-8)


def test_inflection_locus_eq28():
    """Heading rate (eq. (27)) along an integrated spiral changes sign where eq. (28) says."""
    theta0, rho0 = 0.0, 0.93
    steps = 20000
    theta = np.linspace(theta0, 1.2, steps + 1)
    rho = integrate_spiral(theta0, rho0, 1.2, steps)
    ok = rho < np.cos(theta) - 1e-6
    theta, rho = theta[ok], rho[ok]
    x, y = rho * np.cos(theta), rho * np.sin(theta)
    heading = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
    turn = np.gradient(heading)
    flip = np.flatnonzero((turn[:-1] > 0) & (turn[1:] <= 0))
    assert flip.size >= 1
    i = flip[0]
    # eq. (28) normalised: omega t = tan(theta), r = 2 v_p / (omega sqrt(omega^2 t^2 + 4)).
    expected = 2 * math.cos(theta[i]) / math.sqrt(math.tan(theta[i]) ** 2 + 4)
    assert rho[i] == pytest.approx(expected, abs=2e-3)


def test_lemma3_bound():
    F = lambda s: 2 / (s * math.sqrt(s * s + 4)) - 1 / s  # noqa: E731
    res = minimize_scalar(F, bounds=(0.1, 20), method="bounded", options={"xatol": 1e-10})
    assert res.x == pytest.approx(math.sqrt(2 * math.sqrt(5) + 2), rel=1e-5)
    assert res.fun == pytest.approx(-0.15, abs=0.01)
    assert res.fun > -2 + math.sqrt(3)


def test_property4_closer_on_the_same_bar_tracks_longer():
    e = polar(2.0, 120)
    radii = np.linspace(2.6, 4.5, 12)
    starts = np.stack(
        [radii * math.cos(math.radians(-60) + 1e-9), radii * math.sin(math.radians(-60) + 1e-9)],
        axis=1,
    )
    v = tracking_time(starts, e)
    finite = np.isfinite(v.tracking_time)
    assert finite.sum() >= 5
    times = v.tracking_time[finite]
    assert np.all(np.diff(times) <= 1e-9)


def test_spiral_table_matches_direct_integration():
    fam = spiral_family()
    for j in (100, 300, 450):
        i = 60
        if np.isnan(fam.rho[j, i]):
            continue
        direct = integrate_spiral(0.0, fam.sigma[j], fam.theta[i], 5000)[-1]
        assert fam.rho[j, i] == pytest.approx(direct, abs=1e-7)
        assert fam.label(fam.theta[i], fam.rho[j, i]) == pytest.approx(fam.sigma[j], abs=1e-4)


def test_corner_escape_that_algorithm1_misses():
    plan = plan_pursuit(polar(3, 150), polar(1, 120), evader_speed=1.2)
    assert not plan.pursuer_wins
    assert plan.terminal == "corner"
    assert plan.tracking_time == pytest.approx(1 / 1.2, rel=1e-9)


def test_reflection_symmetry_and_scaling():
    rng = np.random.default_rng(3)
    alpha = 1.2
    c, s = math.cos(alpha), math.sin(alpha)
    for _ in range(30):
        p = polar(rng.uniform(0.5, 6), math.degrees(rng.uniform(alpha - math.pi, math.pi)))
        e = polar(rng.uniform(0.5, 6), math.degrees(rng.uniform(alpha - math.pi, math.pi)))
        base = float(tracking_time(p, e, corner_angle=alpha).tracking_time)
        mirror = lambda q: (c * q[0] + s * q[1], s * q[0] - c * q[1])  # noqa: E731
        assert float(tracking_time(mirror(p), mirror(e), corner_angle=alpha).tracking_time) == (
            pytest.approx(base, rel=1e-6, abs=1e-9)
        )
        scaled = tracking_time((2 * p[0], 2 * p[1]), (2 * e[0], 2 * e[1]), corner_angle=alpha)
        assert float(scaled.tracking_time) == pytest.approx(2 * base, rel=1e-6, abs=1e-9)
        fast = tracking_time(p, e, corner_angle=alpha, pursuer_speed=2.0, evader_speed=1.2)
        assert float(fast.tracking_time) == pytest.approx(base / 2, rel=1e-6, abs=1e-9)


def test_degenerate_starts():
    assert plan_pursuit((1.0, 1.0), (-2.0, 1.0)).word == "S*"  # pursuer in S*
    assert plan_pursuit((0.0, 0.0), (-2.0, 1.0)).pursuer_wins  # pursuer at the corner
    at_corner = plan_pursuit((2.0, -1.0), (0.0, 0.0))
    assert at_corner.tracking_time == 0.0 and not at_corner.pursuer_wins
    hidden = plan_pursuit((1.0, -4.0), (-3.0, 2.0))  # the sight line crosses the obstacle
    assert hidden.terminal == "hidden" and hidden.tracking_time == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"corner_angle": 0.0}, "corner_angle"),
        ({"corner_angle": math.pi}, "corner_angle"),
        ({"pursuer_speed": -1.0}, "pursuer_speed"),
        ({"evader_speed": math.nan}, "evader_speed"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        plan_pursuit((2.0, -1.0), (-1.0, 1.0), **kwargs)


def test_positions_in_the_obstacle_are_rejected():
    with pytest.raises(ValueError, match="pursuer"):
        plan_pursuit((-1.0, -1.0), (-1.0, 1.0))
    with pytest.raises(ValueError, match="evader"):
        tracking_time(np.array([[2.0, -1.0]]), (-1.0, -2.0))
    with pytest.raises(ValueError, match="t must be"):
        plan_pursuit((2.0, -1.0), (-1.0, 1.0)).position(-1.0)


def _reachable_disc_visible(pursuer, e0, radius, alpha, n=720) -> bool:
    """Brute force: every sampled point of the evader's geodesic disc is visible from `pursuer`.

    The geodesic disc around a convex corner: points within `radius` of e0 along a free segment,
    plus points within radius - |e0| of the corner. Visibility: the segment misses the open wedge
    (cross products against both edges), independent of the planner's one-bar reduction.
    """
    e0 = np.asarray(e0)
    ang = np.linspace(-math.pi, math.pi, n, endpoint=False)
    pts = [e0 + radius * np.stack([np.cos(ang), np.sin(ang)], 1) * f for f in (0.5, 1.0)]
    extra = radius - float(np.hypot(*e0))
    if extra > 0:
        pts.append(extra * np.stack([np.cos(ang), np.sin(ang)], 1))
    pts = np.concatenate(pts)
    free = ~_in_wedge(pts, alpha)
    direct = ~_segment_hits_wedge(np.broadcast_to(e0, pts.shape), pts, alpha)
    reach = free & (direct | (extra > 0) & (np.hypot(pts[:, 0], pts[:, 1]) <= max(extra, 0)))
    seen = ~_segment_hits_wedge(np.broadcast_to(np.asarray(pursuer), pts.shape), pts, alpha)
    return bool(np.all(seen[reach]))


def _in_wedge(pts, alpha):
    phi = np.mod(np.arctan2(pts[:, 1], pts[:, 0]) - math.pi, 2 * math.pi)
    return (phi > 1e-9) & (phi < alpha - 1e-9)


def _segment_hits_wedge(a, b, alpha, k=64):
    f = np.linspace(0.0, 1.0, k)[None, :, None]
    pts = a[:, None, :] + f * (b - a)[:, None, :]
    phi = np.mod(np.arctan2(pts[..., 1], pts[..., 0]) - math.pi, 2 * math.pi)
    r = np.hypot(pts[..., 0], pts[..., 1])
    inside = (phi > 1e-6) & (phi < alpha - 1e-6) & (r > 1e-6)
    return inside.any(axis=1)


def test_plans_keep_the_reachable_disc_in_view_until_tf():
    """The defining guarantee, checked by brute force along the plan's own path."""
    rng = np.random.default_rng(4)
    checked = 0
    while checked < 12:
        alpha = rng.uniform(0.6, 2.5)
        p = polar(rng.uniform(1, 6), math.degrees(rng.uniform(alpha - math.pi, math.pi)))
        e = polar(rng.uniform(1, 5), math.degrees(rng.uniform(alpha - math.pi, math.pi)))
        plan = plan_pursuit(p, e, corner_angle=alpha)
        if plan.terminal in ("hidden", "star") or plan.tracking_time < 0.2:
            continue
        checked += 1
        assert plan.position(0.0) == pytest.approx(p)
        for t in np.linspace(0.0, plan.tracking_time * 0.98, 12):
            q = plan.position(float(t))
            assert _reachable_disc_visible(q, e, 0.6 * t, alpha), (p, e, alpha, t, plan.word)


def test_segments_are_continuous_and_at_most_full_speed():
    rng = np.random.default_rng(5)
    for _ in range(60):
        alpha = rng.uniform(0.4, 2.8)
        p = polar(rng.uniform(0.5, 7), math.degrees(rng.uniform(alpha - math.pi, math.pi)))
        e = polar(rng.uniform(0.5, 7), math.degrees(rng.uniform(alpha - math.pi, math.pi)))
        ve = rng.uniform(0.3, 1.6)
        plan = plan_pursuit(p, e, corner_angle=alpha, evader_speed=ve)
        for a, b in zip(plan.segments[:-1], plan.segments[1:], strict=True):
            assert a.t1 == pytest.approx(b.t0, abs=1e-9)
            assert np.allclose(a.end, b.position(b.t0), atol=1e-6)
        if plan.segments:
            _, pos = plan.sample_many(0.01)
            step = np.hypot(*np.diff(pos, axis=0).T)
            assert np.all(step <= 0.01 * 1.0 * (1 + 1e-3) + 1e-9)
        value = tracking_time(p, e, corner_angle=alpha, evader_speed=ve)
        if math.isinf(plan.tracking_time):
            assert math.isinf(float(value.tracking_time))
        else:
            assert float(value.tracking_time) == pytest.approx(plan.tracking_time, rel=1e-9)


def test_regression_pursuer_just_ahead_of_the_initial_bar_is_not_given_up():
    """A start a hair ahead of the bar once got t_f* = 0: no grid contact was feasible. Running
    straight at the corner until the bar arrives always is, so the value must be positive."""
    plan = plan_pursuit((2.577009881297508, -0.9628507902313314), (-3.3864095818462916, 1.26857247))
    assert plan.tracking_time > 0.0


def test_pursuer_on_the_bar_starts_by_riding_it():
    """Prop. 2: from the transition region of the bar (between the capture region and the BUP,
    r = v_p R_e / v_e = 3.33 here) the path starts on the spiral: C-ST, or C into S*."""
    e = polar(2.0, 120)
    for r in np.linspace(2.95, 3.3, 6):
        plan = plan_pursuit(polar(r, -60 + 1e-9), e)
        assert plan.word.startswith("C"), (r, plan.word)
        assert plan.segments[0].kind == "C"
    beyond = plan_pursuit(polar(3.4, -60 + 1e-9), e)  # past the BUP: caught at once
    assert beyond.tracking_time == pytest.approx(0.0, abs=1e-6)


def test_plans_stay_out_of_the_obstacle():
    """The one-bar reduction ignores the obstacle; a start beside E2 (or, mirrored, E1) whose
    first bars are still behind it once got a first leg through the obstacle, to a contact on a
    bar inside it (the start below is one). Paths are sampled and tested against the wedge."""
    regression = ((0.041746731878822774, -4.84765724321843), (1.953037784479059, 2.11067718312106))
    rng = np.random.default_rng(8)
    cases = [(math.pi / 2, *regression)]
    while len(cases) < 150:
        alpha = rng.uniform(0.4, 2.8)
        edge = alpha - math.pi if rng.random() < 0.5 else math.pi  # E2 or E1
        inward = 1.0 if edge < 0 else -1.0
        p = polar(rng.uniform(1, 6), math.degrees(edge + inward * rng.uniform(1e-4, 0.1)))
        e = polar(rng.uniform(1, 5), math.degrees(rng.uniform(alpha - math.pi, math.pi)))
        cases.append((alpha, p, e))
    entered = 0
    for alpha, p, e in cases:
        plan = plan_pursuit(p, e, corner_angle=alpha)
        if not plan.segments:
            continue
        _, pos = plan.sample_many(0.01)
        entered += bool(_in_wedge(pos, alpha).any())
    assert entered == 0


# --- S* is closed ---------------------------------------------------------------------------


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
