"""Who wins: a plan that says the evader wins must mean that no strategy reaches S* in time.

Where the evader's bar never sweeps S*'s boundary, every contact's value is capped
at the corner time, and the planner once picked an outer spiral on that tie and tested only it for
a way into S*. The scan below checks the planner's verdict against every contact on a grid of bar
angles, each followed by its spiral, integrated here in physical units (eq. (14), corrected) by a
fixed-step RK4 of its own, and by straight legs into S* that must stay ahead of the bar at every
sample (the one-bar reduction of docs/planner.md, written here in world units; the grid oracle
checks the planner's values without it in test_planner_vs_grid): nothing here depends on the
planner's tie-breaks, tables or normalisation.
"""

from __future__ import annotations

import math

import numpy as np

from policies import plan_pursuit

# A leg counts as winning only with this much time to spare at every sample (seconds), so that
# a start on the very border of the winning region cannot flip the verdict by rounding.
SPARE = 1e-6
N_BARS = 24  # contacts tried per start
N_RIDE = 600  # RK4 steps along each spiral
N_LEAVE = 30  # spiral points from which legs into S* are tried
# Fractions of each leg sampled: evenly, and densely near its end, where the bar speeds up.
LEG_SAMPLES = np.concatenate([np.linspace(0.0, 1.0, 48)[1:-1], 1.0 - np.logspace(-7, -1.5, 16)])
N_TARGETS = 48  # radii on S*'s boundary aimed at, from 0 to 1.5 times the leg's start radius


def reflect(q, alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    return (c * q[0] + s * q[1], s * q[0] - c * q[1])


def polar_angle(q, alpha):
    """Polar angle in free space's range (alpha - pi, pi]."""
    a = math.atan2(q[1], q[0])
    return a + 2 * math.pi if a <= alpha - math.pi else a


def canonical(p, e, alpha):
    """The start with the pursuer below the corner (reflected across S*'s bisector if above)."""
    if polar_angle(p, alpha) > alpha:
        return reflect(p, alpha), reflect(e, alpha)
    return p, e


def safe(pts: np.ndarray, at: np.ndarray, alpha: float, e, ve) -> np.ndarray:
    """Whether the canonical-frame points keep the reachable set in view at times `at`: in S*,
    or ahead of the bar, phi >= phi_e - pi + asin(v_e t / R_e), before the corner time."""
    re = math.hypot(*e)
    phi = np.arctan2(pts[..., 1], pts[..., 0])
    phi = np.where(phi <= alpha - math.pi, phi + 2 * math.pi, phi)
    in_star = (phi >= 0) & (phi <= alpha)
    bar = polar_angle(e, alpha) - math.pi + np.arcsin(np.clip(ve * (at + SPARE) / re, 0.0, 1.0))
    return in_star | ((phi >= bar) & (at + SPARE <= re / ve))


def legs_win(starts, times, alpha, e, vp, ve) -> np.ndarray:
    """Whether some straight leg from each start point (at its time) reaches S* (its boundary ray
    at angle 0 of the canonical frame, or the corner) by the corner time, every sample of it at
    least SPARE before its deadline. Targets: N_TARGETS radii on the ray, the nearest point of
    the ray, and where the heading orthogonal to the last bar meets it (Prop. 1's terminal leg,
    which the best legs into S* run close to)."""
    horizon = math.hypot(*e) / ve
    r0 = np.hypot(starts[:, 0], starts[:, 1])
    last_bar = polar_angle(e, alpha) - math.pi + math.pi / 2
    ux, uy = math.cos(last_bar + math.pi / 2), math.sin(last_bar + math.pi / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        along = np.where(uy > 0, -starts[:, 1] / uy, -1.0)
    aimed = np.where(along > 0, starts[:, 0] + along * ux, 0.0)
    radii = np.concatenate(
        [
            r0[:, None] * np.linspace(0.0, 1.5, N_TARGETS),
            np.maximum(starts[:, 0], 0.0)[:, None],
            np.maximum(aimed, 0.0)[:, None],
        ],
        axis=1,
    )
    targets = np.stack([radii, 0.0 * radii], axis=-1)
    d = targets - starts[:, None, :]
    length = np.hypot(d[..., 0], d[..., 1])
    arrive = times[:, None] + length / vp
    f = LEG_SAMPLES
    pts = starts[:, None, None, :] + d[:, :, None, :] * f[None, None, :, None]
    at = times[:, None, None] + length[..., None] / vp * f
    ok = np.all(safe(pts, at, alpha, e, ve), axis=-1) & (arrive <= horizon - SPARE)
    return ok.any(axis=-1)


def some_strategy_wins(p, e, alpha, vp, ve) -> bool:
    """Straight into S*; or straight to a contact with the bar, ride its spiral, straight in."""
    p, e = canonical(p, e, alpha)
    start = np.array([p])
    if legs_win(start, np.zeros(1), alpha, e, vp, ve)[0]:
        return True
    re = math.hypot(*e)
    bar0 = polar_angle(e, alpha) - math.pi
    rp, fp = math.hypot(*p), polar_angle(p, alpha)
    # every bar at or past the obstacle edge E2, up to the last one
    b = np.linspace(max(bar0, alpha - math.pi), bar0 + math.pi / 2, N_BARS + 2)[1:-1]
    t = re * np.sin(b - bar0) / ve
    off = rp * np.sin(b - fp)
    foot = rp * np.cos(b - fp)
    reach = (vp * t) ** 2 - off**2
    r = np.maximum(foot - np.sqrt(np.maximum(reach, 0.0)), 0.0)
    contact = np.stack([r * np.cos(b), r * np.sin(b)], 1)
    ok = reach >= 0
    if not ok.any():
        return False
    # the straight leg to each contact stays in view (and the contact itself wins if at O)
    f = LEG_SAMPLES
    legs = p + (contact - p)[:, None, :] * f[None, :, None]
    ok &= np.all(safe(legs, t[:, None] * f - 2 * SPARE, alpha, e, ve), axis=1)
    if np.any(ok & (r <= 0)):
        return True
    b, t, r = b[ok & (r > 0)], t[ok & (r > 0)], r[ok & (r > 0)]
    if b.size == 0:
        return False
    # ride each spiral: dr/dt = -sqrt(vp^2 - omega^2 r^2), polar angle on the bar
    horizon = re / ve
    step = (horizon * (1 - 1e-9) - t) / N_RIDE

    def slope(tt, rr):
        omega = ve / np.sqrt(np.maximum(re**2 - (ve * tt) ** 2, 1e-300))
        return -np.sqrt(np.maximum(vp**2 - (omega * rr) ** 2, 0.0)), omega * rr < vp

    points, times = [], []
    alive = np.ones(b.size, dtype=bool)
    tt, rr = t.copy(), r.copy()
    for i in range(N_RIDE):
        k1, in1 = slope(tt, rr)
        k2, _ = slope(tt + step / 2, rr + step / 2 * k1)
        k3, _ = slope(tt + step / 2, rr + step / 2 * k2)
        k4, _ = slope(tt + step, rr + step * k3)
        alive &= in1 & (rr > 0)
        rr = rr + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tt = tt + step
        if np.any(alive & (rr <= 0)):
            return True  # a spiral reaches the corner
        if i % (N_RIDE // N_LEAVE) == 0 and alive.any():
            phi = bar0 + np.arcsin(np.minimum(ve * tt / re, 1.0))
            points.append(np.stack([rr * np.cos(phi), rr * np.sin(phi)], 1)[alive])
            times.append(tt[alive])
    if not points:
        return False
    return bool(legs_win(np.concatenate(points), np.concatenate(times), alpha, e, vp, ve).any())


def acute_starts(n: int, seed: int):
    """Starts near the evader's bar at acute corners, many with the value capped at the corner."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        alpha = float(rng.choice([0.4, 0.7, 1.0, math.pi / 2]))
        vp, ve = 1.0, float(rng.uniform(0.3, 1.6))
        # mostly evaders whose bar never sweeps S*'s boundary (polar angle under pi/2): there the
        # value is capped at the corner time
        top = math.pi / 2 if rng.random() < 0.7 else math.pi
        fe, re = rng.uniform(alpha - math.pi, top), rng.uniform(0.5, 4.0)
        e = (re * math.cos(fe), re * math.sin(fe))
        bar = fe - math.pi
        if bar <= alpha - math.pi:
            continue
        fp, rp = bar + rng.uniform(0.0, 0.6), re / ve * rng.uniform(0.2, 1.2)
        p = (rp * math.cos(fp), rp * math.sin(fp))
        if rng.random() < 0.5:
            p, e = reflect(p, alpha), reflect(e, alpha)
        out.append((p, e, alpha, vp, ve))
    return out


def test_regression_the_capped_tie_picked_a_spiral_that_cannot_reach_s_star():
    p, e = (-0.814566, -3.147836), (1.072127, 2.653837)
    plan = plan_pursuit(p, e, corner_angle=0.7, pursuer_speed=2.0, evader_speed=1.6)
    assert plan.pursuer_wins, (plan.word, plan.terminal, plan.tracking_time)
    assert some_strategy_wins(p, e, 0.7, 2.0, 1.6)  # the independent search agrees


def test_no_strategy_wins_where_the_plan_says_the_evader_does():
    """A scan of many acute starts, the capped-at-the-corner ones among them."""
    lost = capped = 0
    for p, e, alpha, vp, ve in acute_starts(300, seed=8):
        plan = plan_pursuit(p, e, corner_angle=alpha, pursuer_speed=vp, evader_speed=ve)
        if plan.pursuer_wins or plan.terminal == "hidden":
            continue
        lost += 1
        capped += plan.terminal == "corner"
        assert not some_strategy_wins(p, e, alpha, vp, ve), (p, e, alpha, ve, plan.word)
    assert lost >= 40 and capped >= 10, (lost, capped)


def test_the_independent_search_finds_the_planners_wins():
    """The check above is not vacuous: where the planner wins by a margin, so does the search."""
    found = tried = 0
    for p, e, alpha, vp, ve in acute_starts(150, seed=9):
        plan = plan_pursuit(p, e, corner_angle=alpha, pursuer_speed=vp, evader_speed=ve)
        if not plan.pursuer_wins or plan.word == "S*":
            continue
        tried += 1
        found += some_strategy_wins(p, e, alpha, vp, ve)
    assert tried >= 30 and found >= 0.9 * tried, (found, tried)
