"""The pymunk world of corner tracking: the obstacle and the walls as static shapes; the physics.

The agents are points without bodies: `slide` decides where an agent goes by casting its move as
segment queries against the obstacle and the walls (continuous collision detection), stopping
CONTACT_GAP in front of what it runs into and sliding along it; `sees` is the line of sight, a
segment query against the obstacle shrunk by LOS_TOLERANCE. pymunk works in its own units,
PYMUNK_SCALE times the world's. The env (`corner_env.corner_tracking`) documents what this
guarantees; the batched engine (`corner_env.batched`) repeats these queries operation for
operation on the very shapes built here.
"""

from __future__ import annotations

import math

import pymunk

from corner_env.config import CONTACT_GAP, GameConfig

__all__ = [
    "CAST_REACH",
    "LOS_TOLERANCE",
    "MAX_SLIDES",
    "PYMUNK_SCALE",
    "WALL_THICKNESS",
    "build_space",
    "sees",
    "sight_blocker",
    "slide",
    "to_pymunk",
    "wedge_vertices",
]

LOS_TOLERANCE = 1e-6  # length units a sight line may cut into the obstacle and still count as clear
# CONTACT_GAP (from corner_env.config, where the starts' rule needs it): length units an agent keeps
# from a surface it runs into.
MAX_SLIDES = 3  # casts per move: into an edge, along it into a wall, along that into the next
WALL_THICKNESS = 1.0  # length units of the walls outside the arena
# A cast longer than the diagonal of the walls' outer square certainly hits a wall before its end,
# so casts stop there: pymunk places a hit to about 1e-16 of the cast's length, and a cast of the
# longest move GameConfig allows (1e9) would miss CONTACT_GAP by far.
CAST_REACH = 3.0  # in units of (arena_half_width + WALL_THICKNESS); 2 sqrt 2 would do
# pymunk lengths per arena length unit. pymunk 7's polygon segment query skips every face that the
# segment crosses by less than 1e-5 of pymunk's units along the face's normal (Munk2D's
# cpPolyShape.c: `if (an - bn < 10e-6 && an - bn > -10e-6) continue;`): unscaled, a sight line
# cutting the obstacle 1e-5 deep, or a move 1e-5 into a wall, would pass unseen. Scaled by 2**20
# (exact in floating point) that blind spot shrinks to below 1e-11 arena units, under
# CONTACT_GAP and LOS_TOLERANCE.
PYMUNK_SCALE = 2.0**20
_ANY_SHAPE = pymunk.ShapeFilter()  # motion queries see every shape: the obstacle and the walls


def wedge_vertices(
    corner_angle: float, half_width: float, apex: tuple[float, float] = (0.0, 0.0)
) -> list[tuple[float, float]]:
    """The obstacle wedge with its apex at `apex`, clipped to a square of `half_width`."""

    def ray_to_square(angle: float) -> tuple[float, float]:
        c, s = math.cos(angle), math.sin(angle)
        reach = half_width / max(abs(c), abs(s))
        return (reach * c, reach * s)

    start, end = math.pi, math.pi + corner_angle
    corners = [
        (-half_width, -half_width, 1.25 * math.pi),
        (half_width, -half_width, 1.75 * math.pi),
    ]
    inner = [(x, y) for x, y, angle in corners if start < angle < end]
    vertices = [(0.0, 0.0), ray_to_square(start), *inner, ray_to_square(end)]
    return [(x + apex[0], y + apex[1]) for x, y in vertices]


def sight_blocker(config: GameConfig) -> pymunk.Poly:
    """The obstacle, shrunk by LOS_TOLERANCE, as a shape to segment-query the sight line against.

    Moving the apex inward along the obstacle's bisector by LOS_TOLERANCE / sin(corner_angle / 2)
    moves both edges inward by LOS_TOLERANCE, so a sight line through the corner, or grazing an
    edge, misses it. It lives outside the physics space: nothing collides with it, and querying
    the shape itself needs no collision filter.
    """
    alpha = config.corner_angle
    shift = LOS_TOLERANCE / math.sin(alpha / 2.0)
    bisector = math.pi + alpha / 2.0
    apex = (shift * math.cos(bisector), shift * math.sin(bisector))
    reach = config.arena_half_width + WALL_THICKNESS
    vertices = [to_pymunk(x, y) for x, y in wedge_vertices(alpha, reach, apex)]
    shape = pymunk.Poly(pymunk.Body(body_type=pymunk.Body.STATIC), vertices)
    shape.cache_bb()  # a shape outside a space must place its vertices itself
    return shape


def to_pymunk(x: float, y: float) -> tuple[float, float]:
    """World coordinates in pymunk's units (see PYMUNK_SCALE); exact, a power of two."""
    return (x * PYMUNK_SCALE, y * PYMUNK_SCALE)


def build_space(config: GameConfig) -> pymunk.Space:
    """The physics world, in pymunk's units: the obstacle and the walls, static shapes.

    The agents have no bodies in it: `slide` decides where they go by casting against these
    shapes, so pymunk's contact solver has nothing to do, and the agents pass through each other.
    """
    space = pymunk.Space()
    half, thick = config.arena_half_width, WALL_THICKNESS
    wedge = wedge_vertices(config.corner_angle, half + thick)
    shapes = [pymunk.Poly(space.static_body, [to_pymunk(x, y) for x, y in wedge])]
    for left, bottom, right, top in (
        (-half - thick, -half - thick, -half, half + thick),
        (half, -half - thick, half + thick, half + thick),
        (-half - thick, -half - thick, half + thick, -half),
        (-half - thick, half, half + thick, half + thick),
    ):
        wall = pymunk.BB(*to_pymunk(left, bottom), *to_pymunk(right, top))
        shapes.append(pymunk.Poly.create_box_bb(space.static_body, wall))
    space.add(*shapes)
    return space


def slide(
    space: pymunk.Space, config: GameConfig, x: float, y: float, dx: float, dy: float
) -> tuple[float, float]:
    """Where a point agent at (x, y) ends when it tries to move by (dx, dy) in `space`.

    The move is cast as a segment query against the obstacle and the walls (the only shapes in
    the space), at most CAST_REACH * (arena_half_width + WALL_THICKNESS) long. At the first
    surface hit the agent stops CONTACT_GAP in front of it (along the surface's normal), drops the
    part of the rest of its move that points into the surface, and goes on along it: frictionless
    sliding, one cast per surface met, at most MAX_SLIDES. Each stop, and the end of a cast that
    hits nothing, goes through `_settle`; where that finds no clear place, the agent stays at the
    last stop that had one (at worst the leg's start). That happens within a few CONTACT_GAP of
    where an obstacle edge meets a wall at an acute angle, where the nudge off one surface lands
    in the other. (x, y) must itself be clear, as every start and every earlier end is. The end
    lies at most dx, dy's length plus 3 * MAX_SLIDES * CONTACT_GAP from (x, y).
    """
    reach = CAST_REACH * (config.arena_half_width + WALL_THICKNESS)
    for _ in range(MAX_SLIDES):
        # A square root, not math.hypot: the kernel's hypot (the C library's) and Python's can
        # differ in the last bit, and a long move's shortened cast with them. Moves are at most
        # GameConfig's top speed times dt (1e9), so the squares stay finite.
        length = math.sqrt(dx * dx + dy * dy)
        if length == 0.0:
            break
        shorten = min(1.0, reach / length)
        hit = space.segment_query_first(
            to_pymunk(x, y), to_pymunk(x + dx * shorten, y + dy * shorten), 0.0, _ANY_SHAPE
        )
        if hit is None:
            end = _settle(space, config, x + dx, y + dy)
            if end is not None:
                x, y = end
            break
        (nx, ny), (hx, hy) = hit.normal, hit.point
        hx, hy = hx / PYMUNK_SCALE, hy / PYMUNK_SCALE
        stop = _settle(space, config, hx + CONTACT_GAP * nx, hy + CONTACT_GAP * ny)
        if stop is None:  # also a NaN normal
            break
        rest_x, rest_y = x + dx - hx, y + dy - hy
        into = min(0.0, rest_x * nx + rest_y * ny)
        x, y = stop
        dx, dy = rest_x - into * nx, rest_y - into * ny
    return x, y


def _settle(
    space: pymunk.Space, config: GameConfig, x: float, y: float
) -> tuple[float, float] | None:
    """(x, y) if an agent may stop there, else a place at most 2 CONTACT_GAP away, else None.

    An agent may stop inside the arena, at least half of CONTACT_GAP off every shape. A point
    nearer than that to one surface, or less than CONTACT_GAP inside it (a cast that just
    missed a crossing, a nudge off one surface towards another), is pushed along the nearest
    surface's outward gradient to CONTACT_GAP off it, and taken if that place is clear. pymunk's
    point query cannot tell a point beyond the walls' outer face from one in the arena, hence the
    arena test; NaN coordinates fail it.
    """
    probe = 0.5 * CONTACT_GAP * PYMUNK_SCALE
    half = config.arena_half_width
    nearest = space.point_query_nearest(to_pymunk(x, y), probe, _ANY_SHAPE)
    if nearest is not None:
        depth = -nearest.distance / PYMUNK_SCALE  # positive inside the shape
        if depth > CONTACT_GAP:
            return None
        push = CONTACT_GAP + depth
        x, y = x + push * nearest.gradient.x, y + push * nearest.gradient.y
        if space.point_query_nearest(to_pymunk(x, y), probe, _ANY_SHAPE) is not None:
            return None
    return (x, y) if max(abs(x), abs(y)) < half else None  # False for NaN too


def sees(blocker: pymunk.Poly, pursuer: tuple[float, float], evader: tuple[float, float]) -> bool:
    """Whether the sight line from `pursuer` to `evader` misses `blocker` (`sight_blocker`)."""
    return blocker.segment_query(to_pymunk(*pursuer), to_pymunk(*evader)) is None
