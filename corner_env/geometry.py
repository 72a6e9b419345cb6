"""Pure geometry of the corner: polar angles, the obstacle, the star region and the bar.

World frame (the paper's, section III): the corner is the origin O; the obstacle is the closed wedge
of polar angles [pi, pi + corner_angle], with edge E1 on the negative x-axis and edge E2 at polar
angle pi + corner_angle; free space is the open wedge of polar angles (corner_angle - pi, pi); the
star region S* is the closed wedge [0, corner_angle], from where all of free space is visible.

Every function takes plain floats or numpy arrays (broadcasting like numpy; not lists), so a
planner can call it on whole trajectories. They do not check that `corner_angle` lies in (0, pi):
that is `GameConfig`'s job.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from corner_env.rules import in_star


def wrap_angle(angle: ArrayLike, corner_angle: float) -> np.ndarray | np.floating:
    """Wrap `angle` (radians) into the turn (corner_angle - pi, corner_angle + pi].

    That turn starts just past edge E2, so free space reads as (corner_angle - pi, pi) and the
    obstacle as [pi, pi + corner_angle], without a jump anywhere in free space.
    """
    angle = np.asarray(angle, dtype=float)
    turns = np.ceil((angle - (corner_angle - math.pi)) / (2.0 * math.pi)) - 1.0
    # Angles already in the turn have turns == 0 and come back bit for bit.
    return angle - 2.0 * math.pi * turns


def polar_angle(x: ArrayLike, y: ArrayLike, corner_angle: float) -> np.ndarray | np.floating:
    """Polar angle of (x, y) about the corner, in (corner_angle - pi, corner_angle + pi].

    Points of free space get angles in (corner_angle - pi, pi), points of the obstacle angles in
    [pi, pi + corner_angle]. The corner itself gets 0.
    """
    return wrap_angle(np.arctan2(y, x), corner_angle)


def in_star_region(
    x: float | np.ndarray, y: float | np.ndarray, corner_angle: float
) -> np.ndarray | bool:
    """Whether (x, y) lies in the closed star region S* = polar angles [0, corner_angle].

    For corner_angle < pi the wedge is convex: the intersection of the half-plane above the
    x-axis and the half-plane clockwise of the ray at corner_angle (two cross products).
    """
    return in_star(x, y, math.sin(corner_angle), math.cos(corner_angle))


def in_obstacle(
    x: float | np.ndarray, y: float | np.ndarray, corner_angle: float
) -> np.ndarray | bool:
    """Whether (x, y) lies in the closed obstacle wedge, polar angles [pi, pi + corner_angle].

    The obstacle is S* turned by half a turn about the corner, so this is S*'s test at (-x, -y).
    """
    return in_star_region(-x, -y, corner_angle)


def distance_to_obstacle(x: ArrayLike, y: ArrayLike, corner_angle: float) -> np.ndarray:
    """Euclidean distance from (x, y) to the obstacle wedge (0 inside it)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    nearest = np.full(np.broadcast(x, y).shape, np.inf)
    for edge_angle in (math.pi, math.pi + corner_angle):  # edges E1 and E2, rays from the corner
        ux, uy = math.cos(edge_angle), math.sin(edge_angle)
        along = np.maximum(0.0, x * ux + y * uy)
        nearest = np.minimum(nearest, np.hypot(x - along * ux, y - along * uy))
    return np.where(in_obstacle(x, y, corner_angle), 0.0, nearest)


def reflect_across_bisector(point: ArrayLike, corner_angle: float) -> np.ndarray:
    """Mirror points (shape (..., 2)) about the line through O at polar angle corner_angle / 2.

    This reflection maps the obstacle and S* onto themselves and swaps E1 with E2, so a pursuer in
    the upper component of free space (polar angle in (corner_angle, pi)) becomes one in the lower
    component (polar angle in (corner_angle - pi, 0)).
    """
    c, s = math.cos(corner_angle), math.sin(corner_angle)
    point = np.asarray(point, dtype=float)
    if point.shape[-1:] != (2,):
        raise ValueError(f"point must have shape (..., 2), got shape {point.shape}")
    x, y = point[..., 0], point[..., 1]
    return np.stack((c * x + s * y, s * x - c * y), axis=-1)


def bar_angle(
    evader_start: ArrayLike, elapsed: ArrayLike, evader_speed: float, corner_angle: float
) -> np.ndarray | np.floating:
    """Polar angle of the bar for a pursuer in the lower component of free space.

    The bar is the tangent from the corner to the evader's reachable disc (radius
    evader_speed * elapsed about `evader_start`), on the side that rotates counterclockwise as
    the disc grows: the ray at phi_e0 + asin(evader_speed * elapsed / |e0|) (paper section III).
    The pursuer keeps the whole disc in sight while its own polar angle is at least this angle
    minus pi. After the deadline |e0| / evader_speed the evader can reach the corner and the angle
    stays at phi_e0 + pi / 2. For a pursuer in the upper component, reflect the evader start with
    `reflect_across_bisector`, use this, and reflect the answer (angle -> corner_angle - angle).
    """
    evader_start = np.asarray(evader_start, dtype=float)
    radius = np.hypot(evader_start[..., 0], evader_start[..., 1])
    reach = evader_speed * np.asarray(elapsed, dtype=float)
    # asin's domain: the ratio passes 1 after the deadline; an evader starting on the corner has
    # already reached it.
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(radius > 0.0, reach / radius, 1.0)
    spread = np.arcsin(np.clip(ratio, 0.0, 1.0))
    return polar_angle(evader_start[..., 0], evader_start[..., 1], corner_angle) + spread


def unit_vector(vector: ArrayLike) -> np.ndarray:
    """The direction of each vector (shape (..., 2)) as float32; a zero vector stays zero.

    The players' heading commands: one game's (2,) or N games' (N, 2), the same arithmetic.
    """
    vector = np.asarray(vector, dtype=float)
    length = np.hypot(vector[..., 0], vector[..., 1])[..., None]
    direction = np.zeros_like(vector)
    np.divide(vector, length, out=direction, where=length > 0.0)
    return direction.astype(np.float32)


def velocity_toward(position: ArrayLike, target: ArrayLike, reach: float) -> np.ndarray:
    """The action that moves an agent from `position` onto `target`, or towards it at full speed.

    `reach` is how far the agent gets in one step (top speed * dt): a target within it gets the
    shorter command that lands on it instead of overshooting. Points of shape (..., 2): one
    game's or N games'; float32 commands of that shape.
    """
    step = (np.asarray(target, dtype=float) - np.asarray(position, dtype=float)) / reach
    length = np.hypot(step[..., 0], step[..., 1])[..., None]
    np.divide(step, length, out=step, where=length > 1.0)
    return step.astype(np.float32)
