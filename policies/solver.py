"""The universal problem every start reduces to, and its solution: t_f*, who wins, the path's
first contact with the bar and the spiral it rides.

The method is in docs/planner.md ("The game in one bar", "The canonical frame", "The words and how
each is found"), with the paper's errata this module relies on ("Errata and where the paper is
silent") and what each tolerance below is for ("Tolerances and resolutions"). In short:

1. *Reduce to one bar* (`reduce_games`): a pursuer in the lower component keeps the evader's whole
   reachable set in view exactly while its polar angle stays ahead of the bar,
   phi_p(t) >= phi_e - pi + asin(v_e t / R_e), and until the deadline R_e / v_e; the upper
   component is reflected across the bisector of S*.
2. *Normalise*: lengths in k = v_p R_e / v_e, time tau = v_e t / R_e, angles from the initial bar.
   The pursuer sits at (rho0, psi0), the bar at asin(tau), S*'s boundary at `goal`, the edge E2 at
   `edge`.
3. *Solve* (`decide`): straight legs into S*; first contacts with the bar on a grid of bar
   angles, the innermost spiral's refined; that spiral ridden exactly where riding may pay or
   win, and left on the best feasible terminal leg from one of its nodes.
4. *Decide the winner*: where the bar sweeps S*'s boundary, tau* >= sin(goal); elsewhere a
   feasible straight leg into S* or reaching the corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from corner_env.geometry import in_obstacle, wrap_angle
from policies.spirals import (
    FEASIBILITY_TOL,
    HALF_PI,
    bar_rate,
    leave_leg,
    line_margin,
    ride_spiral,
    spiral_family,
    turn_rate,
)

# Bar angles at which the first contact with the bar is tried before refinement.
N_CONTACTS = 65
N_LOCAL = 33  # points of the local refinement grid around the best contact
# Radii (fractions of the leg's start radius) of targets on S*'s boundary tried by straight legs.
# Tried in this order after the nearest point; the corner last: a path that grazes it is fragile
# in the environment's discrete steps.
STAR_TARGETS = np.array([1.0, 0.85, 0.7, 1.2, 0.5, 0.3, 0.15, 0.05, 1e-3])
# Every N-th node of a ridden spiral is tried as the start of a straight leg into S*.
STAR_LEG_STRIDE = 4
# Normalised tracking times this close to 1 are the corner escape (tau = 1, t = R_e / v_e).
CORNER_TOL = 1e-6
# A pursuer this close to the corner (world units) is treated as already in S*.
CORNER_RADIUS = 1e-9
# The innermost spiral is ridden exactly where the table's estimate of riding it comes within
# this (normalised time) of the best straight leg; the table is good to about 1e-5.
RIDE_MARGIN = 1e-3
# A disc that misses a bar by this little (in squared normalised length) still touches it: the
# direct ST's contact is exactly tangent, and rounding must not lose it.
TANGENCY_TOL = 1e-12
SPIRAL_STEPS = 256  # RK4 steps when integrating the one spiral a plan rides


def check_parameters(corner_angle: float, pursuer_speed: float, evader_speed: float) -> None:
    if not (math.isfinite(corner_angle) and 0.0 < corner_angle < math.pi):
        raise ValueError(f"corner_angle must be in (0, pi) radians, got {corner_angle}")
    for name, value in (("pursuer_speed", pursuer_speed), ("evader_speed", evader_speed)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite speed, got {value}")


def check_free(
    name: str, x: np.ndarray, y: np.ndarray, corner_angle: float, games: bool = False
) -> None:
    """Refuse non-finite positions and positions inside the obstacle; with `games`, the message
    names the first bad game's index (x and y are then 1-D, one entry per game)."""
    x, y = np.ravel(x), np.ravel(y)
    where = (lambda i: f" of game {i}") if games else (lambda i: "")
    # The corner itself belongs to the closed obstacle but is a legal (degenerate) position.
    for bad, what in (
        (~(np.isfinite(x) & np.isfinite(y)), "must be finite"),
        (
            in_obstacle(x, y, corner_angle) & (np.hypot(x, y) > 0.0),
            "is inside the obstacle (polar angles [pi, pi + corner_angle])",
        ),
    ):
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{name} position{where(i)} {what}, got ({x[i]:.6g}, {y[i]:.6g})")


@dataclass(frozen=True)
class Reduced:
    """A batch of games in the canonical, normalised frame (step 1 and 2 of the module doc)."""

    rho0: np.ndarray
    psi0: np.ndarray
    goal: np.ndarray
    edge: np.ndarray  # angle of the obstacle edge E2 (the component's other side), from bar0
    mirrored: np.ndarray
    in_star: np.ndarray
    hidden: np.ndarray
    bar0: np.ndarray  # canonical polar angle of the bar at t = 0 (= phi_e - pi there)
    length_unit: np.ndarray  # k = v_p R_e / v_e; 0 where the evader starts at the corner
    time_unit: np.ndarray  # R_e / v_e


def reduce_games(
    px: np.ndarray,
    py: np.ndarray,
    ex: np.ndarray,
    ey: np.ndarray,
    corner_angle: float,
    pursuer_speed: float,
    evader_speed: float,
) -> Reduced:
    """Steps 1 and 2 for 1-D arrays of games, each with its own pursuer (px, py) and evader."""
    r_e = np.hypot(ex, ey)
    phi_p = wrap_angle(np.arctan2(py, px), corner_angle)
    phi_e = wrap_angle(np.arctan2(ey, ex), corner_angle)
    r_p = np.hypot(px, py)
    in_star = ((phi_p >= 0.0) & (phi_p <= corner_angle)) | (r_p <= CORNER_RADIUS)
    mirrored = np.asarray(phi_p > corner_angle)
    phi_p = np.where(mirrored, corner_angle - phi_p, phi_p)
    phi_e_c = np.where(mirrored, corner_angle - phi_e, phi_e)
    bar0 = phi_e_c - math.pi
    psi0 = phi_p - bar0
    hidden = (psi0 < 0.0) & ~in_star
    k = pursuer_speed * r_e / evader_speed
    with np.errstate(divide="ignore", invalid="ignore"):
        rho0 = np.where(k > 0, r_p / k, np.inf)
    return Reduced(
        rho0=rho0,
        psi0=psi0,
        goal=-bar0,
        edge=corner_angle - math.pi - bar0,
        mirrored=mirrored,
        in_star=in_star,
        hidden=hidden,
        bar0=bar0,
        length_unit=k,
        time_unit=r_e / evader_speed,
    )


@dataclass(frozen=True)
class _Contacts:
    """First contacts with the bar at angles theta (broadcast against the starts)."""

    theta: np.ndarray
    rho: np.ndarray  # contact radius; 0 where the pursuer's disc swallows the corner
    feasible: np.ndarray  # reachable, and the straight leg there stays ahead of the bar
    usable: np.ndarray  # inside the usable part: the pursuer can ride on from there
    sigma: np.ndarray  # label of the spiral through the contact (where usable)
    value: np.ndarray  # normalised tracking time of running straight there (-inf: infeasible)
    estimate: np.ndarray  # the spiral table's estimate of riding on from there (where usable)
    wins: np.ndarray  # the straight leg reaches the corner


def _contacts(rho0: np.ndarray, psi0: np.ndarray, edge: np.ndarray, theta: np.ndarray) -> _Contacts:
    """The nearest point of bar(theta) that the pursuer's disc reaches at tau = sin(theta).

    Contacts on a bar still turned behind the obstacle edge E2 (theta < edge) lie in the
    obstacle: infeasible. Every other leg, and all that follows a contact, stays in the wedge
    between E2 and S*'s far side, which is convex (docs/planner.md, "Cases the paper leaves
    out").
    """
    fam = spiral_family()
    tau = np.sin(theta)
    d = theta - psi0
    h = rho0 * np.sin(d)
    foot = rho0 * np.cos(d)
    disc = tau * tau - h * h
    root = np.sqrt(np.maximum(disc, 0.0))
    reach = (disc >= -TANGENCY_TOL) & (foot + root >= 0.0)
    rho = np.maximum(foot - root, 0.0)
    x0, y0 = rho0 * np.cos(psi0), rho0 * np.sin(psi0)
    dx, dy = rho * np.cos(theta) - x0, rho * np.sin(theta) - y0
    length = np.hypot(dx, dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux, uy = np.where(length > 0, dx / length, 0.0), np.where(length > 0, dy / length, 0.0)
    # Arriving on the bar from ahead: at the contact the leg turns no faster than the bar (exact
    # where the interior samples are blind); trivially true for legs that end at the corner.
    ex, ey = rho * np.cos(theta), rho * np.sin(theta)
    arrives = (
        (rho <= 0.0)
        | (length <= 0.0)
        | (turn_rate(ex, ey, ux, uy) <= bar_rate(tau) + FEASIBILITY_TOL)
    )
    candidate = reach & arrives & (theta >= edge)
    margin = line_margin(x0, y0, ux, uy, 0.0, length, psi0, only=candidate)
    feasible = candidate & (margin >= -FEASIBILITY_TOL)
    usable = rho < np.cos(theta)
    # The table is read only where its answer is used (each entry on its own: the same values).
    theta, tau = np.broadcast_to(theta, rho.shape), np.broadcast_to(tau, rho.shape)
    sigma = np.full(rho.shape, np.inf)
    sigma[usable] = fam.label(theta[usable], rho[usable])
    rides_on = usable & feasible
    estimate = np.full(rho.shape, -np.inf)
    estimate[rides_on] = np.maximum(fam.value_at(theta[rides_on], sigma[rides_on]), tau[rides_on])
    wins = feasible & (rho <= 0.0)
    value = np.where(feasible, tau, -np.inf)
    return _Contacts(theta, rho, feasible, usable, sigma, value, estimate, wins)


def _terminal_contact_angle(rho0: np.ndarray, psi0: np.ndarray) -> np.ndarray:
    """Last bar angle the pursuer's disc reaches: where a direct ST terminates (eqs. (38), (39)).

    At tau = sin(theta) the disc of radius tau around the start just touches bar(theta): the
    farthest-turned point the pursuer can be at, reached on the straight leg orthogonal to that bar
    (Prop. 1). Touching means sin(theta) = rho0 sin(theta - psi0) (eq. (38), unsquared), i.e.
    A sin(theta) + B cos(theta) = 0 with A = 1 - rho0 cos(psi0), B = rho0 sin(psi0), whose first
    root after psi0 is below; sin of it is eq. (39) in normalised units. Which root, and whether the
    leg to it stays ahead of the bar, is what eq. (39) alone does not say (docs/planner.md,
    "Eq. (39): where it is and is not valid"): the caller checks the leg. pi/2 when the disc
    keeps reaching the bar until the corner escape.
    """
    phase = np.arctan2(rho0 * np.sin(psi0), 1.0 - rho0 * np.cos(psi0))
    theta = psi0 + np.mod(math.pi - phase - psi0, 2.0 * math.pi)
    return np.minimum(theta, HALF_PI)


@dataclass(frozen=True)
class _Search:
    """What the search over first contacts found for a batch of starts (normalised units)."""

    value: np.ndarray  # best tracking time of a straight leg to a contact, caught there
    theta: np.ndarray  # that contact
    rho: np.ndarray
    to_corner: np.ndarray  # a straight leg reaches the corner: the pursuer wins
    inner: np.ndarray  # a usable contact exists: the innermost spiral's contact is below
    inner_theta: np.ndarray
    inner_rho: np.ndarray
    inner_sigma: np.ndarray
    estimate: np.ndarray  # the table's estimate of riding the innermost spiral
    bound: np.ndarray  # no path outlasts the direct ST's termination, sin(theta_up)
    out_of_reach: np.ndarray  # turned past the last bar: the corner escape, whatever it does


def _search(rho0: np.ndarray, psi0: np.ndarray, edge: np.ndarray) -> _Search:
    """Step 3 of the module doc, for 1-D arrays of normalised starts and their E2 angles.

    Only the innermost spiral reachable is a candidate for riding: by Property 4 (nested spirals,
    and a path scaled towards the corner keeps its polar angles at a lower speed) a rider on it
    can do whatever a rider on an outer spiral can, from the same bar. The caller rides it exactly.
    """
    grid = np.linspace(0.0, HALF_PI, N_CONTACTS)
    theta_up = _terminal_contact_angle(rho0, psi0)
    # Three contacts beside the grid: the direct ST's termination; the bar reaching the pursuer
    # while it runs straight at the corner (always feasible: its polar angle stays psi0); and the
    # first bar out of the obstacle, on E2, for a pursuer that the obstacle keeps from the bars
    # before it (where a straight leg would have cut through the obstacle).
    own = np.minimum(psi0, HALF_PI)
    first_free = np.clip(edge, 0.0, HALF_PI)
    thetas = np.concatenate(
        [
            np.broadcast_to(grid, (rho0.size, grid.size)),
            theta_up[:, None],
            own[:, None],
            first_free[:, None],
        ],
        1,
    )
    c = _contacts(rho0[:, None], psi0[:, None], edge[:, None], thetas)
    n = rho0.size
    pick = np.arange(n)
    best = np.argmax(c.value, axis=1)
    usable = c.usable & c.feasible
    inner = usable.any(axis=1)
    inner_theta, inner_rho = np.zeros(n), np.zeros(n)
    inner_sigma, estimate = np.full(n, np.inf), np.full(n, -np.inf)
    rides = np.flatnonzero(inner)
    if rides.size:
        r = _refine_spiral_contact(
            rho0[rides], psi0[rides], edge[rides], thetas[rides], c.sigma[rides], usable[rides]
        )
        ok = r.feasible & r.usable
        # Where no local contact is usable (float noise at the grid's end) keep the grid's best.
        m = np.argmin(np.where(usable[rides], c.sigma[rides], np.inf), axis=1)
        inner_theta[rides] = np.where(ok, r.theta, c.theta[rides, m])
        inner_rho[rides] = np.where(ok, r.rho, c.rho[rides, m])
        inner_sigma[rides] = np.where(ok, r.sigma, c.sigma[rides, m])
        estimate[rides] = np.where(ok, r.estimate, c.estimate[rides, m])
    out_of_reach = psi0 >= HALF_PI
    bound = np.sin(theta_up)
    value = np.where(out_of_reach, 1.0, np.clip(c.value[pick, best], 0.0, bound))
    return _Search(
        value=value,
        # Out of reach the pursuer holds still: its "contact" is where it stands.
        theta=np.where(out_of_reach, psi0, c.theta[pick, best]),
        rho=np.where(out_of_reach, rho0, c.rho[pick, best]),
        to_corner=c.wins.any(axis=1) & ~out_of_reach,
        inner=inner & ~out_of_reach,
        inner_theta=inner_theta,
        inner_rho=inner_rho,
        inner_sigma=inner_sigma,
        estimate=estimate,
        bound=bound,
        out_of_reach=out_of_reach,
    )


def _refine_spiral_contact(
    rho0: np.ndarray,
    psi0: np.ndarray,
    edge: np.ndarray,
    thetas: np.ndarray,
    sigma: np.ndarray,
    usable: np.ndarray,
) -> _Contacts:
    """The contact on the innermost spiral reachable, refined between grid angles.

    sigma is smooth along the contacts with a single minimum at the tangency of the first leg with
    the spiral (the smooth "ST-C" junction): one vectorised local grid of N_LOCAL angles spanning
    the grid cells either side of the best contact. Being quadratic at the minimum, sigma (and the
    tracking time that follows) is then off by O(step^2) ~ 1e-6.
    """
    score = np.where(usable, sigma, np.inf)
    m = np.argmin(score, axis=1)
    step = HALF_PI / (N_CONTACTS - 1)
    centre = thetas[np.arange(m.size), m]
    local = np.clip(centre[:, None] + step * np.linspace(-1.0, 1.0, N_LOCAL)[None, :], 0, HALF_PI)
    cl = _contacts(rho0[:, None], psi0[:, None], edge[:, None], local)
    s = np.where(cl.feasible & cl.usable, cl.sigma, np.inf)
    i = np.argmin(s, axis=1)
    pick = np.arange(rho0.size)
    return _Contacts(*(getattr(cl, f)[pick, i] for f in _Contacts.__dataclass_fields__))


def _star_targets(r0: np.ndarray, angle: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Radii on S*'s boundary aimed at by straight legs into S*: STAR_TARGETS and the nearest."""
    foot = np.where(goal - angle < HALF_PI, r0 * np.cos(goal - angle), 0.0)
    return np.concatenate([foot[..., None], r0[..., None] * STAR_TARGETS], axis=-1)


def star_legs(
    x0: np.ndarray,
    y0: np.ndarray,
    angle: np.ndarray,
    tau0: np.ndarray,
    goal: np.ndarray,
    targets: slice = slice(None),
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Straight legs from (x0, y0) at tau0 to the `_star_targets` on S*'s boundary.

    Returns (feasible, length, ux, uy) with a last axis over the targets (or the slice `targets`
    of them): feasible where the leg arrives by the corner escape and before the bar reaches S*'s
    boundary, staying ahead of the bar. `angle` is the start's polar angle in the canonical frame
    (it may exceed pi, so it is passed rather than recomputed). Each leg is checked on its own:
    its verdict is the same whatever other legs are checked with it.
    """
    q = _star_targets(np.hypot(x0, y0), angle, goal)[..., targets]
    g = np.asarray(goal)[..., None]
    dx, dy = q * np.cos(g) - x0[..., None], q * np.sin(g) - y0[..., None]
    length = np.hypot(dx, dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux, uy = dx / length, dy / length
    arrival = tau0[..., None] + length
    in_time = (arrival <= 1.0) & (np.arcsin(np.minimum(arrival, 1.0)) <= g) & (length > 0)
    margin = line_margin(
        x0[..., None],
        y0[..., None],
        ux,
        uy,
        tau0[..., None],
        length,
        angle[..., None],
        only=in_time,
    )
    return in_time & (margin >= -FEASIBILITY_TOL), length, ux, uy


def _star_leg_feasible(
    x0: np.ndarray, y0: np.ndarray, angle: np.ndarray, tau0: np.ndarray, goal: np.ndarray
) -> np.ndarray:
    """Whether some straight leg from the 1-D arrays of starts (x0, y0) at tau0 wins (see
    `star_legs`).

    The nearest target is tried first, the others only from the starts it does not win: of the
    starts that a leg wins, the nearest target wins nearly all, and the other targets then need
    checking only for the few starts left.
    """
    wins = star_legs(x0, y0, angle, tau0, goal, slice(0, 1))[0][:, 0]
    rest = np.flatnonzero(~wins)
    if rest.size:
        x, y, a, t, g = (v[rest] for v in (x0, y0, angle, tau0, goal))
        wins[rest] = star_legs(x, y, a, t, g, slice(1, None))[0].any(axis=-1)
    return wins


@dataclass(frozen=True)
class Ride:
    """The innermost spiral ridden exactly from its contact (one start, normalised units)."""

    theta: np.ndarray  # bar angles of the nodes (`policies.spirals.ride_spiral`)
    rho: np.ndarray
    heading: np.ndarray  # of the terminal straight leg from each node
    tau_end: np.ndarray  # when that leg is caught (eq. (18))
    leave: int | None  # node of the best feasible terminal leg (None: ride to the BUP)
    value: float  # tracking time of riding and leaving there: what this path delivers
    win: int | None  # first node from which the pursuer reaches S* (None: it never does)


def _rides(theta1: np.ndarray, rho1: np.ndarray, goal: np.ndarray) -> list[Ride]:
    """Ride the spiral from each contact (theta1, rho1); where to leave it, and whether it wins.

    The value is that of the path itself: the terminal leg leaves from a node the plan's
    SpiralSegment passes through, and its feasibility is checked along the leg (refined). The ride
    wins from the first node where the pursuer, riding on, is on S*'s boundary (the bar sweeps it,
    goal <= pi/2), where a straight leg into S* stays ahead of the bar, where the terminal leg
    crosses into S*, or at the corner.

    Each spiral is integrated on its own; the legs from the nodes of all of them are checked in
    one batch (each leg on its own, so with the same verdicts as ride by ride), so that numpy's
    cost per call is paid once, not once per ride.
    """
    if theta1.size == 0:
        return []
    pairs = zip(theta1.tolist(), rho1.tolist(), strict=True)
    spirals = [ride_spiral(t, r, SPIRAL_STEPS) for t, r in pairs]
    cuts = np.cumsum([theta.size for theta, _, _ in spirals])[:-1]
    every_leave = leave_leg(*(np.concatenate([s[i] for s in spirals]) for i in (0, 1)))
    tau_end_of, heading_of, feasible_of = (np.split(a, cuts) for a in every_leave)
    leave_of, value_of, ends_of, nodes_of = [], [], [], []
    for (theta, _, to_corner), tau_end, feasible, g in zip(
        spirals, tau_end_of, feasible_of, goal.tolist(), strict=True
    ):
        leave = int(np.argmax(np.where(feasible, tau_end, -np.inf))) if feasible.any() else None
        value = float(tau_end[leave]) if leave is not None else float(np.sin(theta[-1:])[0])
        ends = [theta.size - 1] if to_corner else []
        if g <= HALF_PI:
            on_star = theta >= g
            if on_star.any():
                ends.append(int(np.argmax(on_star)))
            if leave is not None and value >= math.sin(g):
                ends.append(leave)
        # Where the bar never sweeps S* only legs into it (or the corner) win; where it does,
        # the value decides, and legs are sought only for a way in before riding on to the
        # corner: from every STAR_LEG_STRIDE-th node, and the last.
        nodes = np.zeros(0, dtype=np.int64)
        if g > HALF_PI or ends:
            nodes = np.unique(np.append(np.arange(0, theta.size, STAR_LEG_STRIDE), theta.size - 1))
        leave_of.append(leave)
        value_of.append(value)
        ends_of.append(ends)
        nodes_of.append(nodes)
    th = np.concatenate([s[0][nodes] for s, nodes in zip(spirals, nodes_of, strict=True)])
    r = np.concatenate([s[1][nodes] for s, nodes in zip(spirals, nodes_of, strict=True)])
    counts = [nodes.size for nodes in nodes_of]
    legs = star_legs(r * np.cos(th), r * np.sin(th), th, np.sin(th), np.repeat(goal, counts))[0]
    wins_of = np.split(legs.any(axis=1) & (r > 0), np.cumsum(counts)[:-1])
    out = []
    for k, (theta, rho, _) in enumerate(spirals):
        ends = ends_of[k]
        if wins_of[k].any():
            ends.append(int(nodes_of[k][np.argmax(wins_of[k])]))
        win = min(ends) if ends else None
        out.append(Ride(theta, rho, heading_of[k], tau_end_of[k], leave_of[k], value_of[k], win))
    return out


def _may_reach_star(sigma: np.ndarray, theta1: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Whether a straight leg into a S* that the bar never sweeps (goal > pi/2) could leave the
    spiral sigma after bar angle theta1 and arrive by the corner time: a necessary condition.

    Read from the table row just inside sigma (spirals nest, so its radius is smaller at every
    bar angle and it lasts longer), with RIDE_MARGIN to spare: the distance from a bar point to
    S*'s boundary grows with its radius, so where even that row is too far, the spiral is too.
    """
    out = np.zeros(sigma.shape, dtype=bool)
    idx = np.flatnonzero((goal > HALF_PI) & np.isfinite(sigma))
    if idx.size == 0:
        return out
    fam = spiral_family()
    j = np.clip(np.searchsorted(fam.sigma, sigma[idx], side="right") - 1, 0, fam.sigma.size - 1)
    rho = fam.rho[j]  # (k, I), NaN past each spiral's end
    theta = fam.theta[None, :]
    step = fam.theta[1] - fam.theta[0]
    off = goal[idx, None] - theta
    distance = np.where(off < HALF_PI, rho * np.sin(np.minimum(off, HALF_PI)), rho)
    need = np.sin(theta) + distance
    after = (theta >= theta1[idx, None] - step) & ~np.isnan(rho)
    out[idx] = np.where(after, need, np.inf).min(axis=1) <= 1.0 + RIDE_MARGIN
    return out


@dataclass(frozen=True)
class Decision:
    """The universal solution of a batch of active starts and who wins."""

    value: np.ndarray  # tau*, normalised tracking time of the universal problem
    wins: np.ndarray
    theta: np.ndarray  # first contact of the best path (or of the winning ride)
    rho: np.ndarray
    rides: list[Ride | None]  # the ride behind the value or the win, where the path rides


def decide(rho0: np.ndarray, psi0: np.ndarray, goal: np.ndarray, edge: np.ndarray) -> Decision:
    """Steps 3 and 4 of the module doc for 1-D arrays of active (visible, outside S*) starts.

    A straight leg into S* is tried first: it decides most winning starts at once, and it also
    decides where the bar sweeps S*'s boundary, since the universal search looks at the nearest
    point of each bar only while any point of S*'s boundary reached ahead of the bar wins (which
    matters where that boundary is swept only at the deadline, goal = pi/2). The search runs for
    the other starts; then the innermost spiral is ridden exactly wherever it may beat the best
    straight leg (by the table's estimate, within RIDE_MARGIN), may reach the corner, or may lead
    into a S* that the bar never sweeps (goal > pi/2; `_may_reach_star`), which only a ride or a
    straight leg decides.
    """
    n = rho0.size
    x0, y0 = rho0 * np.cos(psi0), rho0 * np.sin(psi0)
    wins = _star_leg_feasible(x0, y0, psi0, np.zeros(n), goal)
    value, theta, rho = np.ones(n), np.zeros(n), np.zeros(n)
    rides: list[Ride | None] = [None] * n
    rest = np.flatnonzero(~wins)
    if rest.size:
        sub = _search(rho0[rest], psi0[rest], edge[rest])
        value[rest], theta[rest], rho[rest] = sub.value, sub.theta, sub.rho
        g = goal[rest]
        won = sub.to_corner.copy()
        corner_label = spiral_family().corner_label
        worth = sub.inner & ~won
        worth &= (
            (sub.estimate >= sub.value - RIDE_MARGIN)
            | (sub.inner_sigma <= corner_label + RIDE_MARGIN)
            | _may_reach_star(sub.inner_sigma, sub.inner_theta, g)
        )
        ridden = np.flatnonzero(worth)
        for k, ride in zip(
            ridden, _rides(sub.inner_theta[ridden], sub.inner_rho[ridden], g[ridden]), strict=True
        ):
            better = min(ride.value, float(sub.bound[k])) > value[rest[k]]
            if ride.win is not None or better:
                rides[rest[k]] = ride
                theta[rest[k]], rho[rest[k]] = sub.inner_theta[k], sub.inner_rho[k]
            won[k] |= ride.win is not None
            if better:
                value[rest[k]] = min(ride.value, float(sub.bound[k]))
        won |= (g <= HALF_PI) & (value[rest] >= np.sin(np.minimum(g, HALF_PI)))
        wins[rest] = won
    return Decision(value, wins, theta, rho, rides)
