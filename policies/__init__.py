"""The analytic dominant-strategy pursuer (Zou & Bhattacharya, T-RO 2019), the game's value, and
scripted players. The method, the paper's errata it relies on and its tolerances: docs/planner.md.

    >>> from policies import plan_pursuit
    >>> plan = plan_pursuit((3.0, -1.0), (-2.0, 2.0))
    >>> plan.word, round(plan.tracking_time, 3), plan.pursuer_wins  # doctest: +SKIP
"""

from corner_env import __version__
from policies.paths import PursuitPlan, SpiralSegment, StraightSegment
from policies.planner import plan_pursuit
from policies.players import (
    DominantPursuer,
    PlanAwareEvader,
    RandomEvader,
    ShadowSeekingEvader,
    StraightEvader,
)
from policies.starts import BatchedWinnableStarts, WinnableRule, WinnableStarts
from policies.value import GameValue, game_values, tracking_time

__all__ = [
    "BatchedWinnableStarts",
    "DominantPursuer",
    "GameValue",
    "PlanAwareEvader",
    "PursuitPlan",
    "RandomEvader",
    "ShadowSeekingEvader",
    "SpiralSegment",
    "StraightEvader",
    "StraightSegment",
    "WinnableRule",
    "WinnableStarts",
    "__version__",
    "game_values",
    "plan_pursuit",
    "tracking_time",
]
