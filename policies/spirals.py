"""The bar-riding spirals (C) in the normalised frame, where they form one parameter-free family.

The paper (Zou & Bhattacharya, T-RO 2019, section IV-B) writes the spiral in physical units:
the pursuer rides the bar l_t, which turns with omega(t) = v_e / sqrt(R_e^2 - v_e^2 t^2), at full
speed, so dphi_p/dt = omega and dr_p/dt = -sqrt(v_p^2 - omega^2 r_p^2) (eq. (14) with its typo
corrected: the paper prints omega^2 t^2 under the root). It ends on the boundary of the usable part
(BUP), where omega r_p = v_p (eq. (1)).

Normalisation (derived here, not in the paper). Measure lengths in units of k = v_p R_e / v_e and
time as tau = v_e t / R_e in [0, 1], and let theta = asin(tau) be how far the bar has turned. Then
    * the pursuer's top speed is 1 (it covers k per unit of tau),
    * the bar turns with d theta / d tau = 1 / cos(theta),
    * the usable part of the bar is rho <= cos(theta)  (omega r <= v_p),
    * eq. (14) becomes  d rho / d theta = -sqrt(cos^2 theta - rho^2).
Nothing is left of the speeds, R_e or the corner angle: every spiral of every game is one member of
a single family, labelled here by sigma = rho at theta = 0. The family is tabulated once per
machine (`spiral_family`: built on first use, then kept in a checked cache file) and shared by
every plan, which is what makes the search cheap; the one spiral a plan rides is integrated again
exactly from its contact (`ride_spiral`).

Also derived here: eq. (18) (the terminal ST leg from a point on the bar) in these units reads
    tau_2 / tau_1 = (1 - rho^2) / (1 + rho^2 - 2 rho cos theta_1),
so the value of leaving a spiral, and whether that straight leg stays ahead of the bar, are
universal too and are tabulated with the spirals. docs/planner.md ("The canonical frame", "Eq.
(14): the spiral's radial speed", "The spiral cache") says more.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HALF_PI = 0.5 * math.pi
# Table resolution. Interpolation error on tracking times is O(1e-5) at these sizes (checked in
# tests against a direct high-resolution integration of a single spiral).
N_LABELS = 513  # spirals, sigma in [0, 1]
N_THETA = 513  # stored bar angles in [0, pi/2]
N_LABEL_GRID = 257  # points of rho / cos(theta) in [0, 1] in the label look-up grid
SUBSTEPS = 4  # RK4 substeps between stored bar angles
# Nodes of a ridden spiral lie at most (1 - NODE_SLACK) times the pursuer's run apart (see
# `ride_spiral`); 1e-12 is far above float rounding and far below any effect on a plan's value.
NODE_SLACK = 1e-12
# Bump when the tabulation or the cache file's layout changes, so that an older file is not read.
CACHE_VERSION = 2
# A cached family is used only if these many of its spirals (labels spread evenly over the family,
# the first and the last included), integrated again here, and the values of riding them, and as
# many rows of its label grid, equal the file's to CHECK_TOL (absolute).
CHECK_ROWS = 17
CHECK_TOL = 1e-12
N_LINE_SAMPLES = 24  # samples along a straight leg when checking that it stays ahead of the bar
# A straight leg may touch the bar at its ends; in between it may dip behind it by no more than
# this angle (radians) before it counts as crossing. Absorbs float noise at the tangent points.
FEASIBILITY_TOL = 1e-9
# Sampled leads under this (radians) are refined to the leg's true minimum lead: REFINE_POINTS
# points across the two sample spacings around the smallest one, then a parabola.
REFINE_LEAD = 1e-2
REFINE_POINTS = 49


def spiral_slope(theta: np.ndarray | float, rho: np.ndarray | float) -> np.ndarray:
    """d rho / d theta on a spiral: eq. (14) (corrected) in normalised units.

    The root is clamped at zero: on the BUP the radial speed is exactly zero, and float noise must
    not turn that into NaN. Negative rho continues the spiral smoothly through the corner, which
    keeps the labels continuous near the origin (a pursuer that reaches the corner has won).
    """
    c = np.cos(theta)
    return -np.sqrt(np.maximum(c * c - np.asarray(rho) ** 2, 0.0))


def integrate_spiral(theta0: float, rho0: float, theta_stop: float, steps: int) -> np.ndarray:
    """Integrate one spiral from (theta0, rho0) with RK4; returns rho at `steps + 1` even angles.

    Scalar math rather than numpy: a plan integrates one spiral, where numpy's per-call cost would
    dominate.
    """

    def slope(t: float, r: float) -> float:
        c = math.cos(t)
        return -math.sqrt(max(c * c - r * r, 0.0))

    h = (theta_stop - theta0) / steps
    out = [rho0]
    r, t = rho0, theta0
    for _ in range(steps):
        k1 = slope(t, r)
        k2 = slope(t + 0.5 * h, r + 0.5 * h * k1)
        k3 = slope(t + 0.5 * h, r + 0.5 * h * k2)
        k4 = slope(t + h, r + h * k3)
        r += h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        t += h
        out.append(r)
    return np.array(out)


def ride_spiral(theta1: float, rho1: float, steps: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """The nodes of the spiral a pursuer rides from the bar point (theta1, rho1).

    Returns the bar angles and radii of the nodes, at most `steps + 1` of them at even angles from
    theta1 to pi/2 (RK4 on eq. (14), corrected), up to the last one inside the usable part, and
    whether the spiral reaches the corner (rho <= 0) right after the last node.

    The nodes are the corners of a path the pursuer can drive: consecutive nodes are never farther
    apart than the pursuer runs between their times (slightly less: the factor 1 - NODE_SLACK), so
    a path through them at most at top speed exists (`policies.paths.SpiralSegment` runs circular
    arcs). The exact spiral passes this test with room to spare (a chord is shorter than its arc),
    except where it hardly bends (its inflection, eq. (28)), where the room falls to the RK4 error;
    there a node is moved along its bar onto the circle the pursuer reaches (where the spiral is
    by Property 4: the innermost reachable point of each bar). Scalar math: one spiral per plan,
    where numpy's per-call cost would dominate.
    """
    theta = np.linspace(theta1, HALF_PI, steps + 1)
    h = (HALF_PI - theta1) / steps
    cos_node = np.cos(theta).tolist()
    cos_mid = np.cos(theta[:-1] + 0.5 * h).tolist()
    tau = np.sin(theta).tolist()
    cos_h, sin_h = math.cos(h), math.sin(h)
    sqrt = math.sqrt
    out = [rho1]
    r = rho1
    to_corner = False
    for i in range(steps):
        c0, cm, c1 = cos_node[i], cos_mid[i], cos_node[i + 1]
        k1 = -sqrt(max(c0 * c0 - r * r, 0.0))
        q = r + 0.5 * h * k1
        k2 = -sqrt(max(cm * cm - q * q, 0.0))
        q = r + 0.5 * h * k2
        k3 = -sqrt(max(cm * cm - q * q, 0.0))
        q = r + h * k3
        k4 = -sqrt(max(c1 * c1 - q * q, 0.0))
        nxt = r + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        reach = (tau[i + 1] - tau[i]) * (1.0 - NODE_SLACK)
        off = r * sin_h  # distance from the node to the next bar's line
        if reach <= off:  # the next bar outruns the pursuer: the spiral has met the BUP
            break
        spread = sqrt(reach * reach - off * off)
        nxt = min(max(nxt, r * cos_h - spread), r * cos_h + spread)
        if nxt <= 0.0:
            to_corner = True
            break
        if nxt >= c1:
            break
        out.append(nxt)
        r = nxt
    n = len(out)
    return theta[:n], np.array(out), to_corner


def spiral_heading(theta: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Direction of motion on a spiral at the bar point (theta, rho), in the normalised frame.

    Eq. (14): at unit speed the pursuer turns with the bar, tangential speed rho / cos(theta), and
    spends the rest of its speed going in, radial speed -sqrt(1 - (rho / cos theta)^2).
    """
    tangential = np.clip(rho / np.cos(theta), 0.0, 1.0)
    return theta + np.arctan2(tangential, -np.sqrt(1.0 - tangential**2))


def leave_time(theta: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Normalised time tau_2 at which the straight leg leaving the bar at (theta, rho) is caught.

    Eq. (18) in normalised units. Eq. (18) comes from squaring eq. (15), so the root is checked
    against the unsquared relation rho sin(theta_2 - theta) = sin(theta_2) - sin(theta) by the
    caller
    (`leave_is_feasible`). Values above 1 mean the leg outlasts the bar: the pursuer is not caught
    before the evader reaches the corner (tau = 1).
    """
    tau = np.sin(theta)
    denom = 1.0 + rho * rho - 2.0 * rho * np.cos(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau2 = tau * (1.0 - rho * rho) / denom
    return np.where(denom > 0, tau2, np.inf)


def relative_angle(base: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Polar angle of (x, y) measured from direction `base`, unwrapped around `base`.

    Straight legs here never sweep more than pi around the corner, so measuring from the leg's start
    direction avoids the branch cut of atan2 for games whose angles exceed pi.
    """
    cb, sb = np.cos(base), np.sin(base)
    return base + np.arctan2(cb * y - sb * x, cb * x + sb * y)


def turn_rate(x: np.ndarray, y: np.ndarray, ux: np.ndarray, uy: np.ndarray) -> np.ndarray:
    """Angular speed about the corner of a unit-speed mover at (x, y) heading (ux, uy)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return (x * uy - y * ux) / (x * x + y * y)


def bar_rate(tau: np.ndarray) -> np.ndarray:
    """Angular speed of the bar, d theta / d tau = 1 / cos(theta) (omega(t) of the paper)."""
    with np.errstate(divide="ignore"):
        return 1.0 / np.sqrt(np.maximum(1.0 - np.asarray(tau) ** 2, 0.0))


def _lead(leg: Sequence[np.ndarray], s: np.ndarray) -> np.ndarray:
    """Lead (radians) over the bar of the point `s` along a unit-speed straight leg, given as
    (x0, y0, ux, uy, tau0, base)."""
    x0, y0, ux, uy, tau0, base = leg
    tau = np.minimum(tau0 + s, 1.0)
    return relative_angle(base, x0 + ux * s, y0 + uy * s) - np.arcsin(tau)


def line_margin(
    x0: np.ndarray,
    y0: np.ndarray,
    ux: np.ndarray,
    uy: np.ndarray,
    tau0: np.ndarray | float,
    duration: np.ndarray,
    base: np.ndarray,
    *,
    refine: bool = True,
    only: np.ndarray | None = None,
) -> np.ndarray:
    """Smallest lead (radians) of a unit-speed straight leg over the bar, inside the leg.

    The leg starts at (x0, y0) at time tau0 and runs for `duration` along (ux, uy); the bar is at
    angle asin(tau). All arguments broadcast. The lead is sampled at N_LINE_SAMPLES interior
    points; with `refine`, where the smallest sample is under REFINE_LEAD (and not already
    negative) its minimum is then located between the two samples beside it, so that a leg
    nearly tangent to the bar, whose lead dips below zero between two samples, is not taken for
    feasible. Without it (the spiral table, an estimate only) the sampled minimum is returned.
    Legs outside the mask `only` (those the caller already knows to be infeasible) are not looked
    at and get -inf.
    """
    legs = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (x0, y0, ux, uy, tau0, base, duration))
    )
    if only is not None:
        only = np.broadcast_to(only, legs[0].shape)
        out = np.full(legs[0].shape, -np.inf)
        out[only] = _margin([a[only] for a in legs], refine)
        return out
    return _margin(legs, refine)


def _margin(legs: Sequence[np.ndarray], refine: bool) -> np.ndarray:
    """`line_margin` of the legs (x0, y0, ux, uy, tau0, base, duration), all of one shape."""
    *legs, dur = legs
    f = np.arange(1, N_LINE_SAMPLES + 1) / (N_LINE_SAMPLES + 1)
    samples = _lead([a[..., None] for a in legs], dur[..., None] * f)
    low = samples.min(axis=-1)
    if not refine:
        return low
    # Legs already behind the bar at a sample need no refinement: they are infeasible anyway.
    sel = (low < REFINE_LEAD) & (low >= -FEASIBILITY_TOL)
    if not sel.any():
        return low
    sub = [a[sel][:, None] for a in legs]
    k = np.argmin(samples[sel], axis=-1)
    d = dur[sel]
    # REFINE_POINTS points across the two sample spacings beside the smallest sample...
    s = d[:, None] * (
        (k[:, None] + 2.0 * np.linspace(0.0, 1.0, REFINE_POINTS)) / (N_LINE_SAMPLES + 1)
    )
    f = _lead(sub, s)
    j = np.clip(np.argmin(f, axis=-1), 1, REFINE_POINTS - 2)
    rows = np.arange(d.size)
    f0, f1, f2 = f[rows, j - 1], f[rows, j], f[rows, j + 1]
    # ...then the least value of the parabola through the smallest and its neighbours (where its
    # vertex lies between them), the lead's minimum up to third order in their spacing.
    curve = f0 - 2.0 * f1 + f2
    inside = (curve > 0) & (np.abs(f0 - f2) <= 2.0 * curve)  # the vertex is between them
    with np.errstate(divide="ignore", invalid="ignore"):
        dip = np.where(inside, (f0 - f2) ** 2 / (8.0 * curve), 0.0)
    refined = f1 - dip
    out = np.array(low, copy=True)
    out[sel] = np.minimum(low[sel], refined)
    return out


def leave_leg(
    theta: np.ndarray, rho: np.ndarray, *, refine: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The terminal straight leg from the bar point (theta, rho): (tau_end, direction, feasible).

    Direction is the unit vector's angle: orthogonal to the bar at termination (Prop. 1), turning
    counter-clockwise. When the leg would outlast the bar (tau_2 >= 1) it is aimed orthogonal to the
    last bar (theta = pi/2) and ends at tau = 1, when the evader reaches the corner.
    """
    tau = np.sin(theta)
    tau2 = leave_time(theta, rho)
    outlasts = tau2 >= 1.0
    theta2 = np.where(outlasts, HALF_PI, np.arcsin(np.clip(tau2, 0.0, 1.0)))
    tau_end = np.where(outlasts, 1.0, tau2)
    # Unsquared eq. (15): the leg's length equals the distance to the terminal bar's line.
    residual = rho * np.sin(theta2 - theta) - (np.sin(theta2) - tau)
    genuine = outlasts | ((tau2 > tau) & (theta2 - theta < HALF_PI) & (np.abs(residual) < 1e-7))
    heading = theta2 + HALF_PI
    x0, y0 = rho * np.cos(theta), rho * np.sin(theta)
    ux, uy = np.cos(heading), np.sin(heading)
    usable = rho < np.cos(theta)
    # The leg starts on the bar, so it must at first turn at least as fast as the bar: exact where
    # the interior samples are blind.
    leaves = turn_rate(x0, y0, ux, uy) >= bar_rate(tau) - FEASIBILITY_TOL
    candidate = genuine & usable & leaves & (rho >= 0)
    margin = line_margin(x0, y0, ux, uy, tau, tau_end - tau, theta, refine=refine, only=candidate)
    return tau_end, heading, candidate & (margin >= -FEASIBILITY_TOL)


@dataclass(frozen=True)
class SpiralFamily:
    """The tabulated family. Arrays are indexed [label, bar angle]; NaN where a spiral has ended."""

    sigma: np.ndarray  # (J,) labels: rho at theta = 0
    theta: np.ndarray  # (I,) stored bar angles
    rho: np.ndarray  # (J, I)
    theta_end: np.ndarray  # (J,) where the spiral meets the BUP (rho = cos theta)
    theta_origin: np.ndarray  # (J,) where it reaches the corner (rho = 0); inf if never before BUP
    value: np.ndarray  # (J, I) best normalised tracking time from riding on from there (held
    # at the spiral's last value past its end)
    label_grid: np.ndarray  # (I, X) sigma on the regular grid (theta_i, x = rho / cos theta)

    def label(self, theta: np.ndarray, rho: np.ndarray) -> np.ndarray:
        """Label sigma of the spiral through the bar point(s) (theta, rho), rho <= cos theta."""
        n_theta, n_x = self.label_grid.shape
        ti = np.clip(np.asarray(theta) / HALF_PI * (n_theta - 1), 0.0, n_theta - 1 - 1e-9)
        c = np.cos(theta)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(c > 0, np.asarray(rho) / c, 1.0)
        xi = np.clip(x, 0.0, 1.0) * (n_x - 1 - 1e-9)
        return _bilinear(self.label_grid, ti, xi)

    def value_at(self, theta: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Normalised tracking time of a pursuer on the bar at angle theta on spiral sigma."""
        j = np.interp(sigma, self.sigma, np.arange(self.sigma.size))
        i = np.clip(np.asarray(theta) / HALF_PI * (self.theta.size - 1), 0, self.theta.size - 1)
        return _bilinear(
            self.value,
            np.minimum(j, self.sigma.size - 1 - 1e-9),
            np.minimum(i, self.theta.size - 1 - 1e-9),
        )

    @property
    def corner_label(self) -> float:
        """Largest label whose spiral reaches the corner before the BUP (-inf if none does)."""
        finite = np.isfinite(self.theta_origin)
        return float(self.sigma[finite].max()) if finite.any() else -math.inf

    def origin_angle(self, sigma: np.ndarray) -> np.ndarray:
        """Bar angle at which spiral sigma reaches the corner (inf if it meets the BUP first)."""
        finite = np.isfinite(self.theta_origin)
        if not finite.any():
            return np.full(np.shape(sigma), np.inf)
        last = self.sigma[finite].max()
        out = np.interp(sigma, self.sigma[finite], self.theta_origin[finite])
        return np.where(np.asarray(sigma) <= last, out, np.inf)


def _bilinear(table: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    i0 = np.floor(i).astype(int)
    j0 = np.floor(j).astype(int)
    fi, fj = i - i0, j - j0
    top = table[i0, j0] * (1 - fj) + table[i0, j0 + 1] * fj
    bottom = table[i0 + 1, j0] * (1 - fj) + table[i0 + 1, j0 + 1] * fj
    return top * (1 - fi) + bottom * fi


@functools.lru_cache(maxsize=1)
def spiral_family() -> SpiralFamily:
    """The universal spiral family, tabulated once per machine and loaded once per process.

    Built on first use, it is kept in `cache_path()`: a .npz of plain float arrays and the build
    parameters, read with allow_pickle=False (reading it runs no code). A file is used only if it
    checks out against what it must be (`_check`); one that does not (empty, truncated, foreign,
    edited) is reported in one warning line and replaced by a fresh build. When the cache cannot
    be written, every process builds the family again.
    """
    path = cache_path()
    family, problem = _load(path)
    if family is None:
        if problem is not None:
            _log.warning("spiral cache %s %s: rebuilt", path, problem)
        family = build_spiral_family()
        _save(family, path)
    return family


def cache_path() -> Path:
    """Where the tabulated family is kept: $CORNER_TRACKING_CACHE, else the user cache dir."""
    root = os.environ.get("CORNER_TRACKING_CACHE")
    if root is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "corner-tracking")
    return Path(root) / f"spirals-v{CACHE_VERSION}-{N_LABELS}x{N_THETA}x{SUBSTEPS}.npz"


_FIELDS = ("sigma", "theta", "rho", "theta_end", "theta_origin", "value", "label_grid")
_log = logging.getLogger(__name__)
# What reading a broken or foreign file may raise (zipfile: encrypted members raise RuntimeError,
# unknown compression methods NotImplementedError).
_READ_ERRORS = (
    OSError,
    EOFError,
    ValueError,
    KeyError,
    RuntimeError,
    NotImplementedError,
    zipfile.BadZipFile,
    zlib.error,
)
_NPY_HEADER = 4096  # bytes allowed for a member's .npy header beyond its data


def _build_parameters() -> np.ndarray:
    """What a family's tabulation depends on besides the code: stored with it, checked on load."""
    return np.array([CACHE_VERSION, N_LABELS, N_THETA, SUBSTEPS, N_LABEL_GRID], dtype=np.int64)


def _shapes() -> dict[str, tuple[int, ...]]:
    return {
        "sigma": (N_LABELS,),
        "theta": (N_THETA,),
        "rho": (N_LABELS, N_THETA),
        "theta_end": (N_LABELS,),
        "theta_origin": (N_LABELS,),
        "value": (N_LABELS, N_THETA),
        "label_grid": (N_THETA, N_LABEL_GRID),
    }


def _save(family: SpiralFamily, path: Path) -> None:
    arrays = {f: getattr(family, f) for f in _FIELDS}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f"{path.name}.{os.getpid()}.tmp.npz")
        np.savez(partial, parameters=_build_parameters(), **arrays)
        os.replace(partial, path)  # atomic: a reader sees the old file or the whole new one
    except OSError:
        pass  # no cache: the next process builds the family again


def _load(path: Path) -> tuple[SpiralFamily | None, str | None]:
    """The family cached at `path`, or None and why not (None too where there is no file)."""
    if not path.exists():
        return None, None
    if not path.is_file():  # a folder or a pipe (which would block the reader)
        return None, "is not a regular file"
    try:
        arrays = _read(path)
    except _Unusable as error:
        return None, str(error)
    except _READ_ERRORS as error:
        return None, f"cannot be read ({type(error).__name__}: {error})"
    problem = _check(arrays)
    if problem is not None:
        return None, problem
    return SpiralFamily(**{f: arrays[f] for f in _FIELDS}), None


class _Unusable(Exception):
    """The cache file is not a spiral table of this version (the message says how)."""


def _read(path: Path) -> dict[str, np.ndarray]:
    """The file's arrays, each of the dtype and shape a family of this version has.

    Each member's inflated size is bounded before it is read, so a small file cannot make the
    reader allocate more than a table's worth of memory.
    """
    shapes = {**_shapes(), "parameters": _build_parameters().shape}
    with zipfile.ZipFile(path) as archive:
        sizes = {info.filename: info.file_size for info in archive.infolist()}
    if set(sizes) != {f"{name}.npy" for name in shapes}:
        raise _Unusable("does not hold a spiral table's arrays")
    for name, shape in shapes.items():
        if sizes[f"{name}.npy"] > 8 * math.prod(shape) + _NPY_HEADER:
            raise _Unusable(f"has an oversized member {name!r}")
    out = {}
    with np.load(path, allow_pickle=False) as data:
        for name, shape in shapes.items():
            array = data[name]
            want = np.int64 if name == "parameters" else np.float64
            if array.dtype != want or array.shape != shape:
                raise _Unusable(f"has {name!r} of {array.dtype} {array.shape}, not {shape}")
            out[name] = array
    return out


def _check(arrays: dict[str, np.ndarray]) -> str | None:
    """Why the arrays are not the family this code builds, or None when they are.

    The build parameters must be this code's; the labels and angles equal their closed forms;
    CHECK_ROWS spirals, integrated again from their labels, their end and corner angles, and the
    values of riding them must equal the file's, as must CHECK_ROWS rows of the label grid computed
    again from the stored spirals. The sample is the whole check of the table's entries: an edit
    confined to other rows is not seen (docs/planner.md, "The spiral cache").
    """
    if not np.array_equal(arrays["parameters"], _build_parameters()):
        return "was built with other parameters"
    close = functools.partial(np.allclose, rtol=0.0, atol=CHECK_TOL, equal_nan=True)
    if not (close(arrays["sigma"], _labels()) and close(arrays["theta"], _angles())):
        return "has labels or angles other than this version's"
    rows = np.linspace(0, N_LABELS - 1, CHECK_ROWS).round().astype(int)
    rho, theta_end, theta_origin = _integrate(arrays["sigma"][rows])
    fresh = {
        "rho": rho,
        "theta_end": theta_end,
        "theta_origin": theta_origin,
        "value": _tabulate_values(arrays["theta"], rho, theta_end),
    }
    for name, again in fresh.items():
        stored = arrays[name][rows]
        if not (np.array_equal(np.isfinite(stored), np.isfinite(again)) and close(stored, again)):
            return f"differs from a fresh integration in {name!r}"
    angles = np.linspace(0, N_THETA - 1, CHECK_ROWS).round().astype(int)
    grid = _tabulate_labels(
        arrays["sigma"], arrays["theta"], arrays["rho"], arrays["theta_end"], angles
    )
    if not close(arrays["label_grid"][angles], grid):
        return "differs from a fresh tabulation in 'label_grid'"
    return None


def _labels() -> np.ndarray:
    """The family's labels sigma in [0, 1], denser near 1, where spirals are short and change
    fastest."""
    u = np.linspace(0.0, 1.0, N_LABELS)
    return 1.0 - (1.0 - u) ** 2


def _angles() -> np.ndarray:
    """The stored bar angles."""
    return np.linspace(0.0, HALF_PI, N_THETA)


def build_spiral_family() -> SpiralFamily:
    """Integrate and tabulate the whole family."""
    sigma, theta = _labels(), _angles()
    rho, theta_end, theta_origin = _integrate(sigma)
    value = _tabulate_values(theta, rho, theta_end)
    label_grid = _tabulate_labels(sigma, theta, rho, theta_end)
    return SpiralFamily(sigma, theta, rho, theta_end, theta_origin, value, label_grid)


def _integrate(sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The spirals labelled `sigma` at the stored angles (RK4, SUBSTEPS steps between them).

    Returns rho (NaN once a spiral has met the BUP), the angle where each meets the BUP and the
    angle where each reaches the corner (inf if it meets the BUP first). Each spiral's numbers
    are the same whichever others are integrated with it (elementwise arithmetic only).
    """
    n = sigma.size
    theta = _angles()
    h = (theta[1] - theta[0]) / SUBSTEPS
    rho = np.full((n, N_THETA), np.nan)
    rho[:, 0] = sigma
    r = sigma.copy()
    alive = sigma < 1.0
    theta_end = np.where(alive, HALF_PI, 0.0)
    theta_origin = np.full(n, np.inf)
    t = 0.0
    for i in range(1, N_THETA):
        for _ in range(SUBSTEPS):
            k1 = spiral_slope(t, r)
            k2 = spiral_slope(t + 0.5 * h, r + 0.5 * h * k1)
            k3 = spiral_slope(t + 0.5 * h, r + 0.5 * h * k2)
            k4 = spiral_slope(t + h, r + h * k3)
            r_new = r + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
            g_old, g_new = math.cos(t) - r, math.cos(t + h) - r_new
            ended = alive & (g_new <= 0.0)
            # The BUP crossing, linearly interpolated inside the substep.
            theta_end[ended] = t + h * g_old[ended] / (g_old[ended] - g_new[ended])
            crossed = alive & (r > 0.0) & (r_new <= 0.0)
            theta_origin[crossed] = t + h * r[crossed] / (r[crossed] - r_new[crossed])
            alive &= ~ended
            r = np.where(alive, r_new, r)
            t += h
        rho[alive, i] = r[alive]
    return rho, theta_end, theta_origin


def _tabulate_values(theta: np.ndarray, rho: np.ndarray, theta_end: np.ndarray) -> np.ndarray:
    """Best tracking time from each stored spiral point: ride on, leave on the best feasible leg.

    Prop. 2 says the best leg leaves at the first feasible instant; the maximum over all later
    feasible instants is the same where Prop. 2 holds and cannot be worse where it does not. Riding
    to the BUP (tau = sin(theta_end)) is the fallback when no leg is feasible (Corollary 1 says some
    leg always is before the BUP).
    """
    th = np.broadcast_to(theta, rho.shape)
    ok = ~np.isnan(rho)
    r = np.where(ok, rho, 0.0)
    tau_end, _, feasible = leave_leg(th, r, refine=False)
    leg = np.where(ok & feasible, tau_end, -np.inf)
    suffix = np.maximum.accumulate(leg[:, ::-1], axis=1)[:, ::-1]
    value = np.maximum(suffix, np.sin(theta_end)[:, None])
    # Past a spiral's end, hold its last value: bilinear look-ups near the end then need no NaN
    # handling, and no contact is ever placed on a spiral past its end.
    return np.where(ok, value, np.sin(theta_end)[:, None])


def _tabulate_labels(
    sigma: np.ndarray,
    theta: np.ndarray,
    rho: np.ndarray,
    theta_end: np.ndarray,
    rows: np.ndarray | None = None,
) -> np.ndarray:
    """sigma on a regular (theta, rho / cos theta) grid, for vectorised bilinear look-ups.

    With `rows` (indices of stored angles), only those rows of the grid."""
    x = np.linspace(0.0, 1.0, N_LABEL_GRID)
    # The spiral that meets the BUP exactly at theta labels the BUP point there.
    order = np.argsort(theta_end)
    rows = np.arange(theta.size) if rows is None else rows
    grid = np.empty((rows.size, N_LABEL_GRID))
    for k, i in enumerate(rows):
        th = theta[i]
        c = math.cos(th)
        ok = ~np.isnan(rho[:, i])
        rs = np.append(rho[ok, i], c)
        ss = np.append(sigma[ok], np.interp(th, theta_end[order], sigma[order]))
        idx = np.argsort(rs)
        grid[k] = np.interp(x * c, rs[idx], ss[idx])
    return grid
