"""Two simple scripted players: default opponents for the single-agent views and the demo.

Neither is optimal; the paper's optimal pursuer lives in `policies/`. Both act from the
observation alone, given the `GameConfig` the game was built with.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from corner_env.config import AGENT_RADIUS, GameConfig
from corner_env.corner_tracking import decode_observation
from corner_env.geometry import in_star_region, polar_angle

STAR_MARGIN = 0.2  # length units the pursuer aims past the boundary of S*, so it does get in
CORNER_REACHED = 3.0 * AGENT_RADIUS  # length units from the hidden edge that count as on it


def _unit(x: float, y: float) -> np.ndarray:
    length = math.hypot(x, y)
    if length == 0.0:
        return np.zeros(2, dtype=np.float32)
    return np.array((x / length, y / length), dtype=np.float32)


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
        _, tx, ty = best
        tx += STAR_MARGIN * math.cos(alpha / 2.0)
        ty += STAR_MARGIN * math.sin(alpha / 2.0)
        return _unit(tx - px, ty - py)


class CornerRushEvader:
    """Runs for the corner, then slips along the obstacle edge the pursuer cannot see.

    This is the second way the paper's evader wins (section III): reach the corner before the
    pursuer reaches S*, then move along the hidden edge. The hidden edge is E1 while the pursuer is
    on E2's side of S*'s bisector, E2 otherwise. The rule needs no memory: hugging the hidden edge
    near or past the corner, slide along it; anywhere else, head for the corner's side of it.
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
        if off < CORNER_REACHED and along > -CORNER_REACHED:
            return _unit(along_x, along_y)
        # From the other face of the corner the straight line cuts the obstacle; the frictionless
        # contact slides the evader round the vertex instead.
        target = 0.5 * CORNER_REACHED
        return _unit(target * off_x - ex, target * off_y - ey)
