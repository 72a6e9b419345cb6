"""Independent grid oracle for the value of the corner tracking game.

This module estimates the pursuer's guaranteed tracking time t_f* of the game in
Zou & Bhattacharya, "On Optimal Pursuit Trajectories for Visibility-Based
Target-Tracking Game" (T-RO 2019), Sections III-IV, by brute force on a grid. It
deliberately shares nothing with the analytic planner in ``policies/`` (it does
not even use the paper's bar formulas), so the planner's tests can compare
against it.

Game (Section III): the obstacle is the closed wedge of polar angles
[pi, pi + alpha], 0 < alpha < pi; the star region S* is the wedge [0, alpha].
The evader's reachable set R(t) is the geodesic disc of radius v_e t around e0,
and the pursuer tracks until time t if R(s) lies in its visibility polygon V(p(s))
for all s <= t (the dominant-strategy formulation of Section IV).

Method
------
1. Deadlines.  For a free point x let S(x) = d_geo(e0, shadow(x)) / v_e, the last
   time R(t) is entirely visible from x (the shadow is open, so at d_geo = v_e t
   the disc still is).  Points of S* have an empty shadow and S = inf.

   *Cone lemma.*  The obstacle W is a cone with apex O.  If the segment [x, y]
   meets W at z = (1 - s) x + s y, then for any lambda > 0 the point
   mu z, with mu = 1 / (1 - s + s / lambda) > 0, lies on [x, lambda y] (at
   parameter s / (lambda (1 - s) + s) in (0, 1)) and in W.  Hence whether y is
   hidden from x depends only on the directions of x and y: shadows are unions of
   rays from O, and S(x) depends only on the polar angle of x.

   So S is tabulated on a fine set of directions.  For every pair of table
   directions the exact segment test of :func:`_hidden` (a one-dimensional linear
   program against the wedge's two open half-planes) decides which rays are in
   the shadow; d_geo(e0, ray) is exact: the Euclidean distance from e0 to the ray
   when the ray is visible from e0 (by the cone lemma visibility of rho * u does not
   depend on rho), else |e0| (the geodesic runs through O, and O itself is on the
   ray).  The shadow's infimum is taken over its closure (a hidden ray's table
   neighbours are included), which is exact at table directions because the table
   is closed under theta -> theta +- pi: the only non-edge boundary of a shadow is
   the ray through O pointing away from x.  Between table directions S is
   interpolated linearly.  Nothing here uses the closed form
   R_e sin(clip(delta, 0, pi/2)); the tests compare against it separately.

2. Two reductions, both exact.
   * The pursuer never needs to leave the disc |x| <= |p0|: the radial projection
     onto that disc is 1-Lipschitz (metric projection onto a convex set) and keeps
     every polar angle, hence keeps free space, S and S* (cone lemma), so it maps
     any admissible path to an admissible path with the same deadlines.
   * Before it wins the pursuer stays in the component of free space minus S*
     that holds p0 (the lower one, angles [alpha - pi, 0), or the upper one,
     (alpha, pi]): the components touch only through S*.  The closure of either
     component together with S* lies in a closed half-plane through O (angles
     [alpha - pi, alpha], or [0, pi]) that contains no obstacle interior.
   So the search domain D = half-plane ∩ disc is convex: every straight move
   between two points of D is free, and a graph edge can never cut through the
   obstacle, however thin the wedge is near its apex.

3. Value.  t_f* = sup { S(x) : x reachable safely }, where "safely" means along a
   path each point z of which is reached no later than S(z); the pursuer then
   waits at x until S(x).  Waiting before a point never helps (the constraints are
   upper bounds on arrival times), so it suffices to know the earliest safe
   arrival time T(x): a Dijkstra search on the lattice of D with a wide stencil
   (all primitive offsets of length <= ``stencil_radius`` cells, exact Euclidean
   edge lengths) in which a node whose arrival time exceeds its deadline is
   settled but never expanded.  Nodes are settled in buckets of width h / v_p;
   since every edge is at least h long no node of a bucket can improve another of
   the same bucket, so this is exact Dijkstra.  The pursuer wins as soon as it
   reaches S* safely.  S jumps from finite to inf at S*'s border, so a move into
   S* is checked where it crosses the border, against S's one-sided limit there,
   not at its end.  The constraint S(p(t)) >= t is the paper's state constraint
   (8) written on positions instead of on the bar l_t.

4. Off-lattice finish.  From p0 and from the reached nodes with the largest
   deadlines, straight legs in many headings are followed while every point is on
   time (sampled every half cell, the last on-time instant refined by
   bisection); the best deadline met on a leg is the estimate.  This removes the
   error of the lattice not containing the best waiting point, and resolves
   moves shorter than a cell.

Accuracy
--------
Grid paths are real pursuer paths, checked at their nodes, so the estimate is a
lower bound up to the deadline between two nodes of one edge (the deadline minus
the clock along an edge dips below its end values by at most l^2 |D^2 S| / 8, a
second-order effect; S* is handled exactly as above) and up to interpolating S
between table directions (below 1e-4 of |e0| / v_e).  The main error is the
stencil's metric: lattice paths are up to eps = 1 / cos(atan(1 / c) / 2) - 1
longer (0.09 % for c = 12) than the straight ones they stand for, so the same
search with a pursuer (1 + eps) times faster bounds the value from above.  The
reported error is the change from a grid of half the resolution, plus the larger
of eps * t and that upper bound's excess (finishes nearly tangent to the bar
amplify eps several times), plus the interpolation bound.  When the coarse or the
fast search wins and the fine one does not, the winner itself is uncertain and
the error is inf.  On 50 random configurations where the paper's straight-line
value, eq. (39), applies, the actual error at the default resolution 200 was
1e-5 to 1e-4 relative, at most 2e-3 (for t_f* ~ 0.04), and always inside the
reported error, which is typically 0.1 - 0.2 % of t_f* (up to ~1 % for finishes
nearly tangent to the bar).  A call (three searches) takes 0.1 - 0.4 s.
"""

from __future__ import annotations

import argparse
import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

# Table directions per pi for each of the base grids of _deadline_table; 128 keeps
# the interpolation error of S below 1e-4 of |e0| / v_e (checked in the tests).
_TABLE_STEPS_PER_PI = 128
# Directions just inside the two free components next to S*: S jumps to inf at
# S*'s border, so its one-sided limits there must be tabulated explicitly.
_EDGE_OFFSET = 1e-6
# Angle beside the ray opposite a point at which its (possibly very thin) shadow is probed:
# inside the thinnest shadow tabulated (_EDGE_OFFSET wide), yet wide enough that the probe's
# overlap with the obstacle (of the order of this angle) exceeds _OVERLAP_TOL.
_PROBE_ANGLE = 1e-7
# Angle beside a candidate ray at which `exact_deadline` probes the shadow's closure: the segment
# between two unit vectors this far from opposite overlaps even a 0.3 rad obstacle by far more
# than _OVERLAP_TOL in its parameter.
_CLOSURE_PROBE = 1e-6
# Relative rounding slack of the side-of-border test for points on S*'s border.
_BORDER_SLACK = 1e-12
# Minimum length (in segment parameter) of an overlap with the open obstacle that
# counts as hidden; absorbs rounding for segments passing exactly through O, which
# count as visible.
_OVERLAP_TOL = 1e-8
# Off-lattice finish: how many reached nodes start legs, in how many headings,
# and how many bisection steps refine a leg's last on-time instant.
_LEG_STARTS = 128
_LEG_HEADINGS = 64
_LEG_BISECTIONS = 12
# Bound on the relative error of S between table directions, in units of |e0| / v_e.
_INTERPOLATION_ERROR = 1e-4
DEFAULT_RESOLUTION = 200
DEFAULT_STENCIL_RADIUS = 12


@dataclass(frozen=True)
class GridValue:
    """Grid estimate of the game's value.

    tracking_time: estimated t_f* (math.inf when the pursuer wins).
    pursuer_wins: whether the fine grid reaches S* safely.
    error: estimated absolute error of tracking_time (which is close to a lower
        bound); 0.0 when the fine and the coarse grid both say the pursuer wins,
        math.inf when the searches disagree on the winner.
    coarse_tracking_time: the same estimate on a grid of half the resolution.
    spacing: the fine grid's spacing.
    wait_point: where the fine-grid pursuer waits (or first enters S*).
    arrival_time: when the fine-grid pursuer arrives at wait_point.
    """

    tracking_time: float
    pursuer_wins: bool
    error: float
    coarse_tracking_time: float
    spacing: float
    wait_point: tuple[float, float]
    arrival_time: float


def _cross(ax: ArrayLike, ay: ArrayLike, bx: ArrayLike, by: ArrayLike) -> np.ndarray:
    return ax * by - ay * bx


def _hidden(
    ax: ArrayLike, ay: ArrayLike, bx: ArrayLike, by: ArrayLike, corner_angle: float
) -> np.ndarray:
    """Whether the segment [a, b] meets the open obstacle (broadcasting over arrays).

    The open wedge of angles (pi, pi + alpha) is {z : cross(u_pi, z) > 0} ∩
    {z : cross(z, u_{pi+alpha}) > 0} because alpha < pi.  Both functions are linear
    along the segment, so each holds on a sub-interval of the parameter range
    [0, 1]; the segment is hidden iff the two sub-intervals overlap.
    """
    e1 = (-1.0, 0.0)
    e2 = (math.cos(math.pi + corner_angle), math.sin(math.pi + corner_angle))
    shape = np.broadcast_shapes(np.shape(ax), np.shape(bx))
    lo = np.zeros(shape)
    hi = np.ones(shape)
    for fa, fb in (
        (_cross(e1[0], e1[1], ax, ay), _cross(e1[0], e1[1], bx, by)),
        (_cross(ax, ay, e2[0], e2[1]), _cross(bx, by, e2[0], e2[1])),
    ):
        fa, fb = np.broadcast_to(fa, shape), np.broadcast_to(fb, shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            root = fa / (fa - fb)
        lo = np.where((fa <= 0) & (fb > 0), np.maximum(lo, root), lo)
        hi = np.where((fa > 0) & (fb <= 0), np.minimum(hi, root), hi)
        hi = np.where((fa <= 0) & (fb <= 0), -1.0, hi)
    return hi - lo > _OVERLAP_TOL


def _in_obstacle_interior(point: tuple[float, float], corner_angle: float) -> bool:
    """Whether the point lies strictly inside the obstacle wedge (see _hidden)."""
    e2 = (math.cos(math.pi + corner_angle), math.sin(math.pi + corner_angle))
    x, y = point
    return -y > 0 and x * e2[1] - y * e2[0] > 0


@functools.lru_cache(maxsize=64)
def _deadline_table(
    corner_angle: float, ex: float, ey: float, evader_speed: float, extra_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """Sorted table directions over the free range and the brute-force S there.

    The base grids, each of step pi / _TABLE_STEPS_PER_PI, start at the directions
    where S is not smooth or must be exact: 0 and alpha (S*'s sides, and through
    the shift by pi the obstacle edges), the evader's direction (S = 0 behind it,
    kinks at +- pi/2 from it), ``extra_angle`` (the pursuer's start) and the two
    one-sided limits next to S*.  Each grid is closed under theta -> theta +- pi.
    """
    lo, hi = corner_angle - math.pi, math.pi
    step = math.pi / _TABLE_STEPS_PER_PI
    bases = (
        0.0,
        corner_angle,
        math.atan2(ey, ex),
        extra_angle,
        -_EDGE_OFFSET,
        corner_angle + _EDGE_OFFSET,
    )
    grids = [np.array([lo, hi])]
    for base in bases:
        first = math.ceil((lo - base) / step - 1e-9)
        last = math.floor((hi - base) / step + 1e-9)
        grids.append(base + step * np.arange(first, last + 1))
    theta = np.unique(np.clip(np.concatenate(grids), lo, hi))
    ux, uy = np.cos(theta), np.sin(theta)

    ray_distance = _ray_distance(ex, ey, theta, corner_angle)

    deadline = np.empty(theta.size)
    rows = 256  # bounds the memory of the pairwise visibility block
    for start in range(0, theta.size, rows):
        block = _hidden(
            ux[start : start + rows, None],
            uy[start : start + rows, None],
            ux[None, :],
            uy[None, :],
            corner_angle,
        )
        closure = block.copy()
        closure[:, 1:] |= block[:, :-1]
        closure[:, :-1] |= block[:, 1:]
        deadline[start : start + rows] = np.where(closure, ray_distance, np.inf).min(axis=1)
    # A shadow thinner than the table step (x next to S*) holds no table direction, yet its
    # closure holds the ray opposite x. Probe just either side of that ray with the same exact
    # segment test, and where a probe is hidden count the ray itself.
    # Only free probe directions count: past the obstacle's edges a probe points into the obstacle.
    opposite = lo + np.mod(theta + math.pi - lo, 2.0 * math.pi)
    probe_hidden = np.zeros(theta.size, dtype=bool)
    for side in (-1.0, 1.0):
        probe = opposite + side * _PROBE_ANGLE
        free = (probe > lo) & (probe < hi)
        probe_hidden |= free & _hidden(ux, uy, np.cos(probe), np.sin(probe), corner_angle)
    deadline = np.minimum(
        deadline, np.where(probe_hidden, _ray_distance(ex, ey, opposite, corner_angle), np.inf)
    )
    deadline /= evader_speed
    theta.flags.writeable = False
    deadline.flags.writeable = False
    return theta, deadline


def _ray_distance(ex: float, ey: float, theta: np.ndarray, corner_angle: float) -> np.ndarray:
    """Geodesic distance from e0 to the rays from O at angles theta (see the method, step 1)."""
    radius = math.hypot(ex, ey)
    if radius == 0.0:
        return np.zeros(np.shape(theta))
    ux, uy = np.cos(theta), np.sin(theta)
    seen = ~_hidden(ex / radius, ey / radius, ux, uy, corner_angle)
    foot = np.maximum(0.0, ex * ux + ey * uy)
    euclid = np.hypot(ex - foot * ux, ey - foot * uy)
    return np.where(seen, euclid, radius)


def _interpolate_deadline(
    theta_table: np.ndarray, deadline_table: np.ndarray, theta: np.ndarray
) -> np.ndarray:
    """Linear interpolation of S in the polar angle; inf only between two inf entries."""
    below = np.clip(np.searchsorted(theta_table, theta, "right") - 1, 0, theta_table.size - 1)
    above = np.clip(np.searchsorted(theta_table, theta, "left"), 0, theta_table.size - 1)
    s_lo, s_hi = deadline_table[below], deadline_table[above]
    gap = theta_table[above] - theta_table[below]
    weight = np.divide(theta - theta_table[below], gap, out=np.zeros_like(theta), where=gap > 0)
    lo_inf, hi_inf = np.isinf(s_lo), np.isinf(s_hi)
    with np.errstate(invalid="ignore"):
        mixed = s_lo + weight * (s_hi - s_lo)
    # Next to S* one neighbour is inf: the point is outside S* (S*'s sides are in
    # the table), so take the finite one-sided limit.
    return np.where(lo_inf & hi_inf, np.inf, np.where(lo_inf, s_hi, np.where(hi_inf, s_lo, mixed)))


def deadline(
    points: np.ndarray,
    evader: tuple[float, float],
    *,
    corner_angle: float = math.pi / 2,
    evader_speed: float = 0.6,
) -> np.ndarray:
    """Brute-force deadline S(x) (inf in S*) at an (..., 2) array of free points."""
    points = np.asarray(points, dtype=float)
    theta_table, deadline_table = _deadline_table(
        float(corner_angle), float(evader[0]), float(evader[1]), float(evader_speed), 0.0
    )
    theta = np.arctan2(points[..., 1], points[..., 0])
    values = _interpolate_deadline(theta_table, deadline_table, theta)
    return np.where((points[..., 0] == 0) & (points[..., 1] == 0), np.inf, values)


def exact_deadline(
    points: np.ndarray,
    evader: tuple[float, float],
    *,
    corner_angle: float = math.pi / 2,
    evader_speed: float = 0.6,
) -> np.ndarray:
    """S(x) at an (..., 2) array of free points without the table: exact up to rounding.

    The shadow of x is one sector of rays (cone lemma), and d_geo(e0, ray) grows as the ray turns
    away from e0's direction (it is |e0| sin of the angle between them, then |e0|), so its least
    value over the sector's closure is at the ray nearest e0's direction: e0's own direction if it
    is in the shadow, else one of the sector's two sides, the ray opposite x or an obstacle edge.
    Those rays are tested with the exact segment test from x's direction (cone lemma), the ray
    opposite x also _CLOSURE_PROBE either side of it, for the closure (the shadow is open there);
    the least distance over the hidden ones is S(x) (inf in S*, where none is). Shadows thinner
    than the probe (x that close to S*) may be missed.
    """
    points = np.asarray(points, dtype=float)
    norm = np.hypot(points[..., 0], points[..., 1])
    safe = np.where(norm > 0, norm, 1.0)
    x, y = points[..., 0] / safe, points[..., 1] / safe
    lo, hi = corner_angle - math.pi, math.pi
    opposite = np.mod(np.arctan2(y, x) + math.pi - lo, 2.0 * math.pi) + lo
    result = np.full(x.shape, np.inf)
    for ray in (opposite, np.full(x.shape, lo), np.full(x.shape, hi)):
        hidden = _hidden(x, y, np.cos(ray), np.sin(ray), corner_angle)
        if ray is opposite:  # a side of the open shadow: in its closure if just beside it is
            for side in (-1.0, 1.0):
                probe = np.clip(ray + side * _CLOSURE_PROBE, lo, hi)
                hidden |= _hidden(x, y, np.cos(probe), np.sin(probe), corner_angle)
            hidden &= ray <= hi  # from S* the opposite ray points into the obstacle
        distance = _ray_distance(evader[0], evader[1], ray, corner_angle) / evader_speed
        result = np.where(hidden, np.minimum(result, distance), result)
    # e0 itself in the shadow: hidden from the start.
    e0_hidden = _hidden(x, y, evader[0], evader[1], corner_angle)
    result = np.where(e0_hidden, 0.0, result)
    return np.where(norm == 0, np.inf, result)


@dataclass(frozen=True)
class _Domain:
    """The search domain D of one start, its deadlines and its border with S*.

    D = {normal . z >= 0} ∩ {|z| <= radius}.  Inside D, S* is the side of the ray
    ``border`` where side * cross(border, z) >= 0.
    """

    theta_table: np.ndarray
    deadline_table: np.ndarray
    radius: float
    normal: tuple[float, float]
    border: tuple[float, float]
    side: float
    border_deadline: float

    @staticmethod
    def of(
        start_angle: float,
        radius: float,
        corner_angle: float,
        theta_table: np.ndarray,
        deadline_table: np.ndarray,
    ) -> _Domain:
        """The domain for a start at polar angle start_angle outside S* (reduction 2)."""
        if start_angle < 0.0:  # lower component, half-plane of angles [alpha - pi, alpha]
            normal, border_angle, side = (math.sin(corner_angle), -math.cos(corner_angle)), 0.0, 1.0
            outside = -_EDGE_OFFSET
        else:  # upper component, half-plane of angles [0, pi]
            normal, border_angle, side = (0.0, 1.0), corner_angle, -1.0
            outside = corner_angle + _EDGE_OFFSET
        limit = float(_interpolate_deadline(theta_table, deadline_table, np.array(outside)))
        border = (math.cos(border_angle), math.sin(border_angle))
        return _Domain(theta_table, deadline_table, radius, normal, border, side, limit)

    def deadline(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """S at the points (x, y)."""
        values = _interpolate_deadline(self.theta_table, self.deadline_table, np.arctan2(y, x))
        return np.where((x == 0) & (y == 0), np.inf, values)  # O sees everything

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether the points (x, y) lie in D."""
        slack = 1e-9 * self.radius  # keeps points that lie on D's boundary
        return (np.hypot(x, y) <= self.radius + slack) & (
            self.normal[0] * x + self.normal[1] * y >= -slack
        )

    def enters_late(
        self,
        ax: ArrayLike,
        ay: ArrayLike,
        a_time: ArrayLike,
        bx: ArrayLike,
        by: ArrayLike,
        b_time: ArrayLike,
    ) -> np.ndarray:
        """Whether the straight move a -> b crosses into S* after S's limit at the border.

        b may lie on the border itself, where rounding (cos(pi/2) != 0) can put its cross
        product a hair on the wrong side: _BORDER_SLACK absorbs that, and the crossing
        parameter is clipped to [0, 1].
        """
        ca = self.side * _cross(self.border[0], self.border[1], ax, ay)
        cb = self.side * _cross(self.border[0], self.border[1], bx, by)
        crosses = (ca < 0) & (cb >= -_BORDER_SLACK * (np.hypot(bx, by) + 1.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            at = np.where(crosses, np.clip(ca / (ca - cb), 0.0, 1.0), 0.0)
        return crosses & (a_time + at * (b_time - a_time) > self.border_deadline)


@dataclass(frozen=True)
class _Lattice:
    """The Dijkstra result on one lattice (arrays are flattened row-major)."""

    x: np.ndarray
    y: np.ndarray
    shape: tuple[int, int]
    inside: np.ndarray
    deadline: np.ndarray
    arrival: np.ndarray
    reached: np.ndarray
    won_node: int


def _stencil(radius: int) -> np.ndarray:
    """Primitive lattice offsets of length <= radius (longer multiples are redundant)."""
    return np.array(
        [
            (i, j)
            for i in range(-radius, radius + 1)
            for j in range(-radius, radius + 1)
            if (i or j) and i * i + j * j <= radius * radius and math.gcd(i, j) == 1
        ]
    )


def _dijkstra(
    domain: _Domain,
    pursuer: tuple[float, float],
    pursuer_speed: float,
    spacing: float,
    stencil_radius: int,
) -> _Lattice:
    """Earliest safe arrival times on the lattice h Z^2 ∩ D (method step 3)."""
    cells = math.ceil(domain.radius / spacing) + stencil_radius
    axis = spacing * np.arange(-cells, cells + 1)
    grid_x, grid_y = np.meshgrid(axis, axis)
    inside = domain.contains(grid_x, grid_y)
    # Crop to D's bounding box plus a stencil-wide margin that stays outside D, so
    # neighbour indices never leave the array.
    rows, cols = np.nonzero(inside)
    pad = stencil_radius
    r0, r1, c0, c1 = rows.min() - pad, rows.max() + pad + 1, cols.min() - pad, cols.max() + pad + 1
    grid_x, grid_y, inside = grid_x[r0:r1, c0:c1], grid_y[r0:r1, c0:c1], inside[r0:r1, c0:c1]
    shape = grid_x.shape
    x, y, inside = grid_x.ravel(), grid_y.ravel(), inside.ravel()
    dl = domain.deadline(x, y)

    offsets = _stencil(stencil_radius)
    step_index = offsets[:, 0] + offsets[:, 1] * shape[1]
    step_time = spacing * np.hypot(offsets[:, 0], offsets[:, 1]) / pursuer_speed

    # Straight moves from p0 itself (D is convex) seed the search.
    px, py = pursuer
    from_start = np.hypot(x - px, y - py)
    arrival = np.full(x.size, np.inf)
    seed = inside & (from_start <= stencil_radius * spacing)
    arrival[seed] = from_start[seed] / pursuer_speed
    seed = np.flatnonzero(seed)
    late = domain.enters_late(px, py, 0.0, x[seed], y[seed], arrival[seed])
    arrival[seed[late]] = np.inf

    settled = np.zeros(x.size, dtype=bool)
    reached = np.zeros(x.size, dtype=bool)  # settled within their deadline
    won_node = -1
    bucket = spacing / pursuer_speed
    while True:
        open_nodes = ~settled & np.isfinite(arrival)
        if not open_nodes.any():
            break
        upper = (math.floor(arrival[open_nodes].min() / bucket) + 1) * bucket
        batch = np.flatnonzero(open_nodes & (arrival < upper))
        settled[batch] = True
        safe = batch[arrival[batch] <= dl[batch]]
        reached[safe] = True
        won = safe[np.isinf(dl[safe])]
        if won.size:
            won_node = int(won[np.argmin(arrival[won])])
            break
        target = safe[:, None] + step_index[None, :]
        source = np.broadcast_to(safe[:, None], target.shape)
        candidate = arrival[safe][:, None] + step_time[None, :]
        keep = inside[target] & ~settled[target]
        target, source, candidate = target[keep], source[keep], candidate[keep]
        into_star = np.isinf(dl[target])
        keep = ~into_star
        keep[into_star] = ~domain.enters_late(
            x[source[into_star]],
            y[source[into_star]],
            arrival[source[into_star]],
            x[target[into_star]],
            y[target[into_star]],
            candidate[into_star],
        )
        np.minimum.at(arrival, target[keep], candidate[keep])
    return _Lattice(x, y, shape, inside, dl, arrival, reached, won_node)


def _final_legs(
    domain: _Domain,
    starts: np.ndarray,
    start_times: np.ndarray,
    pursuer_speed: float,
    spacing: float,
    cells: int,
) -> tuple[float, np.ndarray, float]:
    """Best deadline met on straight on-time legs ``cells`` cells long (method step 4).

    Returns the deadline, the point where it is met and the time of arrival there.
    """
    angles = np.linspace(0.0, 2.0 * math.pi, _LEG_HEADINGS, endpoint=False)
    heading = np.stack([np.cos(angles), np.sin(angles)], axis=-1)[None]
    shape = (starts.shape[0], _LEG_HEADINGS)
    clock = np.broadcast_to(start_times[:, None], shape)
    sx, sy = np.broadcast_to(starts[:, None, 0], shape), np.broadcast_to(starts[:, None, 1], shape)

    def along(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Deadline at leg time tau (broadcast over starts x headings) and punctuality."""
        point = starts[:, None, :] + pursuer_speed * tau[..., None] * heading
        px, py = point[..., 0], point[..., 1]
        value = domain.deadline(px, py)
        on_time = domain.contains(px, py) & (clock + tau <= value)
        return value, on_time & ~domain.enters_late(sx, sy, clock, px, py, clock + tau)

    # Legs are sampled every half cell; a leg counts up to its first late sample,
    # and the last on-time instant before that sample is found by bisection.
    samples = np.linspace(0.0, cells * spacing / pursuer_speed, 2 * cells + 1)
    values, on_time = along(np.broadcast_to(samples[:, None, None], (samples.size, *shape)))
    good = np.logical_and.accumulate(on_time, axis=0)
    met = np.where(good, values, -np.inf)
    score, score_tau = met.max(axis=0), samples[met.argmax(axis=0)]
    last = good.sum(axis=0) - 1  # the first sample is the start itself, on time
    lo, hi = samples[last], samples[np.minimum(last + 1, samples.size - 1)]
    for _ in range(_LEG_BISECTIONS):
        mid = 0.5 * (lo + hi)
        ok = along(mid)[1]
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    end_value = along(lo)[0]
    better = end_value > score
    score, score_tau = np.where(better, end_value, score), np.where(better, lo, score_tau)

    if np.isposinf(score).any():  # entering S* wins; report the earliest entry
        pick = np.argmin(np.where(np.isposinf(score), clock + score_tau, np.inf))
    else:
        pick = np.argmax(score)
    i, j = np.unravel_index(pick, shape)
    tau = float(score_tau[i, j])
    return float(score[i, j]), starts[i] + pursuer_speed * tau * heading[0, j], clock[i, j] + tau


@dataclass(frozen=True)
class _Solution:
    """Result of one grid search; the lattice (None if the start decides the game
    exactly) feeds the CLI's picture."""

    value: float
    wait_point: tuple[float, float]
    arrival_time: float
    spacing: float
    lattice: _Lattice | None


def _solve(
    pursuer: tuple[float, float],
    evader: tuple[float, float],
    corner_angle: float,
    pursuer_speed: float,
    evader_speed: float,
    resolution: int,
    stencil_radius: int,
) -> _Solution:
    """One search on a lattice of spacing |p0| / resolution (method steps 1-4)."""
    px, py = pursuer
    start_radius = math.hypot(px, py)
    start_angle = math.atan2(py, px)
    if start_radius == 0.0 or 0.0 <= start_angle <= corner_angle:
        return _Solution(math.inf, pursuer, 0.0, 0.0, None)
    if _hidden(px, py, evader[0], evader[1], corner_angle):
        # R(0) = {e0} is already out of sight: there is no tracking time at all.
        return _Solution(0.0, pursuer, 0.0, 0.0, None)
    tables = _deadline_table(corner_angle, evader[0], evader[1], evader_speed, start_angle)
    domain = _Domain.of(start_angle, start_radius, corner_angle, *tables)
    start_deadline = float(domain.deadline(np.float64(px), np.float64(py)))
    spacing = start_radius / resolution
    lattice = _dijkstra(domain, pursuer, pursuer_speed, spacing, stencil_radius)
    if lattice.won_node >= 0:
        node = lattice.won_node
        point = (float(lattice.x[node]), float(lattice.y[node]))
        return _Solution(math.inf, point, float(lattice.arrival[node]), spacing, lattice)

    nodes = np.flatnonzero(lattice.reached)
    nodes = nodes[np.argsort(lattice.deadline[nodes])[::-1][:_LEG_STARTS]]
    starts = np.concatenate([[[px, py]], np.column_stack([lattice.x[nodes], lattice.y[nodes]])])
    start_times = np.concatenate([[0.0], lattice.arrival[nodes]])
    value, point, when = _final_legs(
        domain, starts, start_times, pursuer_speed, spacing, stencil_radius
    )
    if value <= start_deadline:  # waiting at p0 is as good
        return _Solution(start_deadline, pursuer, 0.0, spacing, lattice)
    return _Solution(value, (float(point[0]), float(point[1])), float(when), spacing, lattice)


def _validate(
    pursuer: tuple[float, float],
    evader: tuple[float, float],
    corner_angle: float,
    pursuer_speed: float,
    evader_speed: float,
) -> None:
    if not 0.0 < corner_angle < math.pi:
        raise ValueError(f"corner_angle must lie in (0, pi), got {corner_angle}")
    if pursuer_speed <= 0.0 or evader_speed <= 0.0:
        raise ValueError("speeds must be positive")
    for name, point in (("pursuer", pursuer), ("evader", evader)):
        if _in_obstacle_interior(point, corner_angle):
            raise ValueError(f"{name} start {point} lies inside the obstacle")


def grid_tracking_time(
    pursuer: tuple[float, float],
    evader: tuple[float, float],
    *,
    corner_angle: float = math.pi / 2,
    pursuer_speed: float = 1.0,
    evader_speed: float = 0.6,
    resolution: int = DEFAULT_RESOLUTION,
    stencil_radius: int = DEFAULT_STENCIL_RADIUS,
) -> GridValue:
    """Estimate the pursuer's guaranteed tracking time t_f* by a grid search.

    ``resolution`` is the number of grid spacings per |p0| (the radius of the
    search disc); a search with half of it and one with a slightly faster pursuer
    give the error estimate (see the module docstring).  A
    start from which the evader is hidden has t_f* = 0; one in S* wins at once.
    Raises ValueError for a start inside the obstacle or parameters outside the
    game's definition.
    """
    pursuer = (float(pursuer[0]), float(pursuer[1]))
    evader = (float(evader[0]), float(evader[1]))
    _validate(pursuer, evader, corner_angle, pursuer_speed, evader_speed)
    metric = 1.0 / math.cos(math.atan(1.0 / stencil_radius) / 2.0) - 1.0
    game = (pursuer, evader, float(corner_angle))
    fine = _solve(*game, pursuer_speed, evader_speed, resolution, stencil_radius)
    coarse = _solve(*game, pursuer_speed, evader_speed, max(resolution // 2, 2), stencil_radius)
    # Lattice paths are up to `metric` slower than the paths they stand for, so a
    # pursuer that much faster bounds the value from above; near-tangential
    # finishes amplify this, which the a-priori term alone would miss.
    boosted = _solve(
        *game, pursuer_speed * (1.0 + metric), evader_speed, resolution, stencil_radius
    )

    fine_wins = math.isinf(fine.value)
    if fine.lattice is None:
        error = 0.0  # decided at the start (p0 in S*, or e0 hidden from p0): exact
    elif fine_wins:
        error = 0.0 if math.isinf(coarse.value) else math.inf
    elif math.isinf(coarse.value) or math.isinf(boosted.value):
        error = math.inf  # the winner itself is uncertain
    else:
        error = (
            abs(fine.value - coarse.value)
            + max(metric * fine.value, boosted.value - fine.value)
            + _INTERPOLATION_ERROR * math.hypot(*evader) / evader_speed
        )
    return GridValue(
        tracking_time=fine.value,
        pursuer_wins=fine_wins,
        error=error,
        coarse_tracking_time=coarse.value,
        spacing=fine.spacing,
        wait_point=fine.wait_point,
        arrival_time=fine.arrival_time,
    )


def _plot(solution: _Solution, evader: tuple[float, float], path: str) -> None:
    """Deadline field, the safely reached set and the waiting point, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lattice = solution.lattice
    if lattice is None:
        raise ValueError("nothing to draw: the game is decided at the start")
    grid = [a.reshape(lattice.shape) for a in (lattice.x, lattice.y)]
    shown = np.where(lattice.inside & np.isfinite(lattice.deadline), lattice.deadline, np.nan)
    fig, ax = plt.subplots(figsize=(7, 7))
    mesh = ax.pcolormesh(*grid, shown.reshape(lattice.shape), shading="nearest")
    fig.colorbar(mesh, ax=ax, label="deadline S(x)")
    ax.contour(*grid, lattice.reached.reshape(lattice.shape).astype(float), [0.5], colors="red")
    ax.plot(*solution.wait_point, "r*", markersize=14, label="wait point")
    ax.plot(*evader, "wo", markeredgecolor="k", label="evader start")
    ax.plot(0.0, 0.0, "k+", markersize=12)
    ax.set_aspect("equal")
    ax.legend(loc="best")
    ax.set_title(f"grid t_f = {solution.value:.4f} (red: safely reached)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    """CLI: print the grid estimate for one configuration."""
    parser = argparse.ArgumentParser(description="Grid estimate of the corner game's value.")
    parser.add_argument("--pursuer", nargs=2, type=float, required=True, metavar=("X", "Y"))
    parser.add_argument("--evader", nargs=2, type=float, required=True, metavar=("X", "Y"))
    parser.add_argument("--polar", action="store_true", help="points are (radius, angle in rad)")
    parser.add_argument("--corner-angle", type=float, default=math.pi / 2)
    parser.add_argument("--pursuer-speed", type=float, default=1.0)
    parser.add_argument("--evader-speed", type=float, default=0.6)
    parser.add_argument("--resolution", type=int, default=DEFAULT_RESOLUTION)
    parser.add_argument("--png", help="draw the fine grid into this file (e.g. under /tmp)")
    opts = parser.parse_args(argv)

    def point(values: list[float]) -> tuple[float, float]:
        if opts.polar:
            return (values[0] * math.cos(values[1]), values[0] * math.sin(values[1]))
        return (values[0], values[1])

    pursuer, evader = point(opts.pursuer), point(opts.evader)
    speeds = (opts.corner_angle, opts.pursuer_speed, opts.evader_speed)
    result = grid_tracking_time(
        pursuer,
        evader,
        corner_angle=speeds[0],
        pursuer_speed=speeds[1],
        evader_speed=speeds[2],
        resolution=opts.resolution,
    )
    print(result)
    if opts.png:
        solution = _solve(pursuer, evader, *speeds, opts.resolution, DEFAULT_STENCIL_RADIUS)
        _plot(solution, evader, opts.png)
        print(f"picture written to {opts.png}")


if __name__ == "__main__":
    main()
