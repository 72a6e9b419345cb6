"""Two simple scripted players: default opponents for the single-agent views and the demo.

Neither is optimal; the paper's optimal pursuer lives in `policies/`. Both act from the
observation alone, given the `GameConfig` the game was built with.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from corner_env.config import GameConfig
from corner_env.geometry import in_star_region, polar_angle, unit_vector, velocity_toward
from corner_env.rules import decode_observation

STAR_MARGIN = 0.2  # length units the pursuer aims past the boundary of S*, so it does get in
# Length units off the hidden edge's line that the corner-rushing evader runs along it. Not zero:
# the corner belongs to the obstacle, and observations (float32) place an agent to about 1e-6.
# From a pursuer at polar angle -phi the evader is hidden once EDGE_OFFSET * cot(phi) past the
# corner, a few hundredths of a step unless the pursuer is all but in S*.
EDGE_OFFSET = 1e-4


class StarSeekingPursuer:
    """Heads straight, at full speed, for the nearest point of the star region S*.

    It aims STAR_MARGIN past S*'s boundary along S*'s bisector and stands still once inside. The
    straight line never crosses the obstacle: from either component of free space it sweeps polar
    angles towards S*, away from the obstacle. It ignores the evader, so it loses whenever the
    evader can break the line of sight before the pursuer gets to S*.
    """

    def __init__(self, config: GameConfig | None = None) -> None:
        self.config = config if config is not None else GameConfig()

    def act(self, observation: ArrayLike) -> np.ndarray:
        """Velocity command (fraction of top speed) towards S*."""
        alpha = self.config.corner_angle
        px, py = decode_observation(observation, self.config).pursuer
        if in_star_region(px, py, alpha):
            return np.zeros(2, dtype=np.float32)
        best = None
        for edge in (0.0, alpha):  # the two boundary rays of S*
            ux, uy = math.cos(edge), math.sin(edge)
            along = max(0.0, px * ux + py * uy)
            gap = math.hypot(px - along * ux, py - along * uy)
            if best is None or gap < best[0]:
                best = (gap, along * ux, along * uy)
        assert best is not None  # two rays were measured
        _, tx, ty = best
        tx += STAR_MARGIN * math.cos(alpha / 2.0)
        ty += STAR_MARGIN * math.sin(alpha / 2.0)
        return unit_vector((tx - px, ty - py))


class CornerRushEvader:
    """Runs for the corner, then slips along the obstacle edge the pursuer cannot see.

    This is the second way the paper's evader wins (section III): reach the corner before the
    pursuer reaches S*, then move along the hidden edge. The hidden edge is E1 while the pursuer is
    on E2's side of S*'s bisector, E2 otherwise. The rule needs no memory: within EDGE_OFFSET of the
    hidden edge's line, on the edge's side of the corner (on either side of the line) or just
    behind the corner (on the line's free side only), run along it, away from the corner; anywhere
    else run straight for the point EDGE_OFFSET off the corner on the edge's free side, landing on
    it exactly. Behind the corner the line's other side is free space beside the other edge: a run
    along the hidden edge from there runs into the other edge and stops on it (or slides away
    along it), so an evader whose last step ends there, just short of the corner, heads for the
    point off the corner too. The straight line stays in free space: the line from a point of
    free space to the corner does (the obstacle is a convex cone at the corner), and this one
    ends next to it, on the free side.
    """

    def __init__(self, config: GameConfig | None = None) -> None:
        self.config = config if config is not None else GameConfig()

    def act(self, observation: ArrayLike) -> np.ndarray:
        """Velocity command (fraction of top speed) for the evader."""
        alpha = self.config.corner_angle
        seen = decode_observation(observation, self.config)
        pursuer_angle = float(polar_angle(seen.pursuer[0], seen.pursuer[1], alpha))
        if pursuer_angle < alpha / 2.0:  # hidden edge E1; free space is on its left
            edge, outward = math.pi, math.pi / 2.0
        else:  # hidden edge E2; free space is on its right
            edge, outward = math.pi + alpha, math.pi + alpha + math.pi / 2.0
        along_x, along_y = math.cos(edge), math.sin(edge)
        off_x, off_y = math.cos(outward), math.sin(outward)
        ex, ey = seen.evader
        along = ex * along_x + ey * along_y
        off = ex * off_x + ey * off_y
        behind_beside_other_edge = along < 0.0 and off <= 0.0
        if (
            along > -EDGE_OFFSET
            and -EDGE_OFFSET < off < 2.0 * EDGE_OFFSET
            and not behind_beside_other_edge
        ):
            return unit_vector((along_x, along_y))
        target = (EDGE_OFFSET * off_x, EDGE_OFFSET * off_y)
        return velocity_toward(seen.evader, target, self.config.evader_speed * self.config.dt)
