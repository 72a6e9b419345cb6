"""The game's parameters, validated once: `GameConfig`, the limits it enforces, and `Scenario`,
the kind of game a config describes."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, cast

# Length units an agent keeps from a surface it runs into, and the least distance a start may have
# from the walls and the obstacle. pymunk's casts and point queries are unreliable on a surface
# (within about 1e-15 of one they report the point inside, with an arbitrary normal), so the
# physics never leaves an agent there; far below LOS_TOLERANCE, so that sliding along an edge
# changes no verdict of the sight line but the exact ones at the edge.
CONTACT_GAP = 1e-9

# Limits of what `GameConfig` accepts, each for the reason given.
# Away from 0 and pi the wedge is no sliver: pymunk builds it as a proper polygon, and the sight
# line's tolerance (LOS_TOLERANCE / sin(corner_angle / 2) at the apex) stays within 0.002.
MIN_CORNER_ANGLE = 1e-3  # radians; corner_angle lies in [MIN_CORNER_ANGLE, pi - MIN_CORNER_ANGLE]
# Up to this size float64 resolves CONTACT_GAP at the walls 500 times over (its spacing at 1e4 is
# 1.8e-12); down to the lower one, LOS_TOLERANCE is at most a thousandth of the arena.
ARENA_HALF_WIDTH_RANGE = (1e-3, 1e4)  # length units
# Top speeds and dt: every product below (a move, a reward, the horizon) stays finite and the
# render frame rate round(1 / dt) an ordinary number. Moves of any length these allow are safe.
SPEED_RANGE = (1e-6, 1e6)  # length units per second
DT_RANGE = (1e-6, 1e3)  # seconds per step
MAX_CYCLES_LIMIT = 10**9  # steps; the horizon max_cycles * dt stays below 1e12 s
# The parameters in which the games of one batch may differ from each other: each game of the
# batched engine (`BatchedGame.reset(configs=...)`), each start of a benchmark suite; the others
# (steps, horizon, arena, start distances) are the batch's.
PER_GAME_FIELDS = ("corner_angle", "pursuer_speed", "evader_speed")


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:  # an int beyond float's range, such as 10**400
        raise ValueError(f"{name} must be finite, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _within(name: str, value: object, low: float, high: float, unit: str) -> float:
    value = _real(name, value)
    if not low <= value <= high:
        raise ValueError(
            f"{name} must be a positive number in [{low:g}, {high:g}] {unit}, got {value!r}"
        )
    return value


def _sensing_range(value: object) -> float:
    allowed = "a positive number of length units, or math.inf for no limit"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"sensing_range must be {allowed}, got {value!r}")
    try:
        sensing_range = float(value)
    except OverflowError:  # an int beyond float's range: farther than any arena
        sensing_range = math.inf
    if not sensing_range > 0.0:  # False for NaN too
        raise ValueError(f"sensing_range must be {allowed}, got {value!r}")
    return sensing_range


# The obstacles and the agents' motion a `Scenario` names: the only ones the engines build.
OBSTACLES = ("wedge",)
DYNAMICS = "holonomic"


@dataclass(frozen=True)
class Scenario:
    """The kind of game a `GameConfig` describes: its obstacles, what the pursuer senses and how
    the agents move, for code that solves some kinds of game and not others to say which.

    `GameConfig.scenario` derives it from the config. Today's game, `Scenario()`, is one convex
    wedge, unlimited sensing and holonomic agents (any heading, up to top speed); the paper's
    analysis solves that kind, for every corner angle and pair of speeds, and the code built on it
    (the analytic players, the winnable starts, the score cards) refuses the others by name
    (`policies.value.check_solved`). A finite sensing range is the one variant so far.
    """

    obstacles: tuple[str, ...] = OBSTACLES
    """The obstacles, by kind: the wedge at the corner (`GameConfig.corner_angle`)."""
    sensing_range: float = math.inf
    """How far the pursuer sees, as `GameConfig.sensing_range`; math.inf: no limit."""
    dynamics: str = DYNAMICS
    """How both agents move: holonomic, any direction at up to top speed."""

    def __post_init__(self) -> None:
        # A description of a game the engines do not build would name a game nothing plays.
        if self.obstacles != OBSTACLES:
            raise ValueError(f"obstacles must be {OBSTACLES}, got {self.obstacles!r}")
        if self.dynamics != DYNAMICS:
            raise ValueError(f"dynamics must be {DYNAMICS!r}, got {self.dynamics!r}")
        object.__setattr__(self, "sensing_range", _sensing_range(self.sensing_range))

    @property
    def name(self) -> str:
        """A short name: "corner" for today's game, "corner_sensing_range" with a finite range."""
        return "corner" if math.isinf(self.sensing_range) else "corner_sensing_range"

    def __str__(self) -> str:
        if math.isinf(self.sensing_range):
            return "the corner game with unlimited sensing (sensing_range = inf)"
        return (
            f"the corner game with sensing range {self.sensing_range:g} "
            f"(sensing_range = {self.sensing_range!r})"
        )


@dataclass(frozen=True)
class GameConfig:
    """Parameters of the corner tracking game (paper section III); lengths in arena units.

    Each field is checked against the limits named in its docstring; a value outside them raises
    `ValueError` naming the field and its allowed range.

    `scenario` names the kind of game the config describes (`Scenario`): the defaults describe
    today's game, "corner" (unlimited sensing); a finite `sensing_range` makes it
    "corner_sensing_range", which the code built on the game's value refuses
    (`policies.value.check_solved`).
    """

    corner_angle: float = math.pi / 2
    """Opening angle of the obstacle wedge at the corner, radians, in [0.001, pi - 0.001]:
    the paper's (0, pi) less MIN_CORNER_ANGLE at each end."""
    pursuer_speed: float = 1.0
    """Top speed of the pursuer, length units per second, in SPEED_RANGE = [1e-6, 1e6]."""
    evader_speed: float = 0.6
    """Top speed of the evader, length units per second, in SPEED_RANGE (the paper's a = 0.6)."""
    dt: float = 0.05
    """Seconds of game time per step, in DT_RANGE = [1e-6, 1e3]."""
    max_cycles: int = 400
    """Steps until the episode is truncated (the horizon), a whole number in [1, 10**9]."""
    arena_half_width: float = 10.0
    """Half the side of the square arena centred on the corner, length units, in
    ARENA_HALF_WIDTH_RANGE = [1e-3, 1e4]."""
    terminate_in_star: bool = True
    """Whether the episode ends (pursuer wins) as soon as the pursuer enters S*."""
    pursuer_distance: tuple[float, float] = (1.0, 6.0)
    """(low, high) distance from the corner of a random pursuer start, with
    low > 0, low <= high <= arena_half_width and high > CONTACT_GAP."""
    evader_distance: tuple[float, float] = (1.0, 6.0)
    """(low, high) distance from the corner of a random evader start, as `pursuer_distance`."""
    sensing_range: float = math.inf
    """How far the pursuer sees, length units, positive; infinite (the default, the paper's game)
    or not: the pursuer sees the evader while the sight line misses the obstacle and the two are
    at most this far apart."""

    def __post_init__(self) -> None:
        # Normalise while validating, so numpy scalars and lists compare and hash like the
        # defaults (object.__setattr__ is the documented way to do that in a frozen dataclass).
        set_field = object.__setattr__
        corner_angle = _real("corner_angle", self.corner_angle)
        if not MIN_CORNER_ANGLE <= corner_angle <= math.pi - MIN_CORNER_ANGLE:
            raise ValueError(
                f"corner_angle must lie in (0, pi), at least {MIN_CORNER_ANGLE:g} from either end: "
                f"[{MIN_CORNER_ANGLE:g}, pi - {MIN_CORNER_ANGLE:g}] radians, got {corner_angle!r}"
            )
        set_field(self, "corner_angle", corner_angle)
        for name in ("pursuer_speed", "evader_speed"):
            value = _within(name, getattr(self, name), *SPEED_RANGE, "length units per second")
            set_field(self, name, value)
        set_field(self, "dt", _within("dt", self.dt, *DT_RANGE, "seconds"))
        half = _within(
            "arena_half_width", self.arena_half_width, *ARENA_HALF_WIDTH_RANGE, "length units"
        )
        set_field(self, "arena_half_width", half)
        max_cycles = self.max_cycles
        if (
            isinstance(max_cycles, bool)
            or not isinstance(max_cycles, numbers.Integral)
            or not 1 <= max_cycles <= MAX_CYCLES_LIMIT
        ):
            raise ValueError(
                f"max_cycles must be a whole number of steps in [1, {MAX_CYCLES_LIMIT}], "
                f"got {max_cycles!r}"
            )
        set_field(self, "max_cycles", int(max_cycles))
        if not isinstance(self.terminate_in_star, bool):
            raise ValueError(
                f"terminate_in_star must be True or False, got {self.terminate_in_star!r}"
            )
        for name in ("pursuer_distance", "evader_distance"):
            set_field(self, name, self._distance_range(name, getattr(self, name)))
        set_field(self, "sensing_range", _sensing_range(self.sensing_range))

    def _distance_range(self, name: str, value: object) -> tuple[float, float]:
        allowed = (
            f"a pair (low, high) with 0 < low <= high <= arena_half_width = "
            f"{self.arena_half_width} and high > CONTACT_GAP = {CONTACT_GAP}"
        )
        if isinstance(value, str | bytes):  # two characters would unpack as a pair
            raise ValueError(f"{name} must be {allowed}, got {value!r}")
        try:
            first, second = cast("tuple[object, object]", value)  # unpacked: checked here
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be {allowed}, got {value!r}") from None
        low, high = _real(f"{name}[0]", first), _real(f"{name}[1]", second)
        # Zero would allow a start at the corner, which is part of the obstacle; farther than the
        # arena's half-width would put some directions through a wall; every start keeps
        # CONTACT_GAP from the obstacle, so a range closer to the corner than that has none.
        if not (0.0 < low <= high <= self.arena_half_width and high > CONTACT_GAP):
            raise ValueError(f"{name} must be {allowed}, got {value!r}")
        return (low, high)

    @classmethod
    def from_arguments(cls, arguments: Mapping[str, Any]) -> GameConfig:
        """The config of these fields (the others at their defaults), as the env's keyword
        arguments give them; a name that is no field raises TypeError naming the fields."""
        names = [field.name for field in fields(cls)]
        unknown = sorted(set(arguments) - set(names))
        if unknown:
            raise TypeError(f"unknown game parameters {unknown}; the parameters are {names}")
        return cls(**arguments)

    def to_record(self) -> dict[str, Any]:
        """The fields as strict JSON values: all of them but `sensing_range` where it is infinite.
        JSON has no infinity, and a record without the range is the unlimited game, as every file
        written before the range existed is; `GameConfig(**record)` gives the config back."""
        record = asdict(self)
        if math.isinf(self.sensing_range):
            del record["sensing_range"]
        return record

    @property
    def scenario(self) -> Scenario:
        """The kind of game this config describes (`Scenario`)."""
        return Scenario(sensing_range=self.sensing_range)

    @property
    def horizon(self) -> float:
        """Seconds of game time until truncation: max_cycles * dt."""
        return self.max_cycles * self.dt

    @property
    def speed_ratio(self) -> float:
        """The paper's a = evader_speed / pursuer_speed."""
        return self.evader_speed / self.pursuer_speed
