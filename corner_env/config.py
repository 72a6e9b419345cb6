"""The game's parameters, validated once: `GameConfig`."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _positive(name: str, value: object) -> float:
    value = _real(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class GameConfig:
    """Parameters of the corner tracking game (paper section III); lengths in arena units."""

    corner_angle: float = math.pi / 2
    """Opening angle of the obstacle wedge at the corner, radians, in (0, pi)."""
    pursuer_speed: float = 1.0
    """Top speed of the pursuer, length units per second, positive."""
    evader_speed: float = 0.6
    """Top speed of the evader, length units per second, positive (the paper's a = 0.6)."""
    dt: float = 0.05
    """Seconds of game time per step, positive."""
    max_cycles: int = 400
    """Steps until the episode is truncated (the horizon), a positive whole number."""
    arena_half_width: float = 10.0
    """Half the side of the square arena centred on the corner, length units."""
    terminate_in_star: bool = True
    """Whether the episode ends (pursuer wins) as soon as the pursuer enters S*."""
    pursuer_distance: tuple[float, float] = (1.0, 6.0)
    """(low, high) distance from the corner of a random pursuer start."""
    evader_distance: tuple[float, float] = (1.0, 6.0)
    """(low, high) distance from the corner of a random evader start."""

    def __post_init__(self) -> None:
        # Normalise while validating, so numpy scalars and lists compare and hash like the
        # defaults (object.__setattr__ is the documented way to do that in a frozen dataclass).
        set_field = object.__setattr__
        corner_angle = _real("corner_angle", self.corner_angle)
        if not 0.0 < corner_angle < math.pi:
            raise ValueError(f"corner_angle must lie in (0, pi) radians, got {corner_angle!r}")
        set_field(self, "corner_angle", corner_angle)
        for name in ("pursuer_speed", "evader_speed", "dt", "arena_half_width"):
            set_field(self, name, _positive(name, getattr(self, name)))
        if isinstance(self.max_cycles, bool) or not isinstance(self.max_cycles, numbers.Integral):
            raise ValueError(
                f"max_cycles must be a positive whole number of steps, got {self.max_cycles!r}"
            )
        if self.max_cycles < 1:
            raise ValueError(
                f"max_cycles must be a positive whole number of steps, got {self.max_cycles!r}"
            )
        set_field(self, "max_cycles", int(self.max_cycles))
        if not isinstance(self.terminate_in_star, bool):
            raise ValueError(
                f"terminate_in_star must be True or False, got {self.terminate_in_star!r}"
            )
        for name in ("pursuer_distance", "evader_distance"):
            set_field(self, name, self._distance_range(name, getattr(self, name)))

    def _distance_range(self, name: str, value: object) -> tuple[float, float]:
        allowed = (
            f"a pair (low, high) with 0 < low <= high <= arena_half_width = {self.arena_half_width}"
        )
        try:
            low, high = value  # type: ignore[misc]
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be {allowed}, got {value!r}") from None
        low, high = _real(f"{name}[0]", low), _real(f"{name}[1]", high)
        # Zero would allow a start at the corner, which is part of the obstacle; farther than the
        # arena's half-width would put some directions through a wall.
        if not 0.0 < low <= high <= self.arena_half_width:
            raise ValueError(f"{name} must be {allowed}, got {value!r}")
        return (low, high)

    @property
    def horizon(self) -> float:
        """Seconds of game time until truncation: max_cycles * dt."""
        return self.max_cycles * self.dt

    @property
    def speed_ratio(self) -> float:
        """The paper's a = evader_speed / pursuer_speed."""
        return self.evader_speed / self.pursuer_speed
