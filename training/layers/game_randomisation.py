"""One policy for many games: games drawn per episode, and an observation that names the game.

The `angles` and `speeds` suites of `training.evaluation.score_cards` play corner angles from 0.5 to
2.5 rad and speed ratios v_e / v_p from 0.3 to 1.3, a game per start. The env's 10 numbers say
nothing about which game is played, so a policy trained on one game plays every other one blind.
With `--corner-angle-range LOW HIGH` and/or `--evader-speed-range LOW HIGH` (`RunArgs`), the
training scripts draw each episode's game uniformly from those ranges (`GameDraw`), then its start
by that game's own rule (winnable starts, if on: `DrawnGameStarts`, the start sampler of the
training's vector envs, on the batched engine and the pymunk env alike), its opponents for that
game (`training.layers.vec_envs.DrawnGameOpponents`), and the learner sees the env's observation
followed by the game's parameters (`observe_game`, `training.layers.vec_envs.VecGameParameters`).
`--imitate` plays its episodes in games drawn the same way (`training.sb3.imitation.collect`):

| Index | Observation                                            | Min | Max |
|-------|--------------------------------------------------------|-----|-----|
| 0-9   | the env's observation (its table), in the canonical frame if the model plays there | | |
| 10    | cos(corner_angle)                                      | -1  | 1   |
| 11    | sin(corner_angle)                                      | 0   | 1   |
| 12    | evader_speed / pursuer_speed (the paper's a)           | 0   | inf |

Why these: the corner angle enters the game as a direction, that of S*'s upper side (polar angle
corner_angle; the obstacle's edge E2 is its opposite), and `training.features.CornerFeatures`
gives the network every position's direction about the corner as a (cos, sin) pair too, so the
one direction that changes from game to game comes in the same terms. The speeds enter the
paper's solution only through a = v_e / v_p (its S* condition, bar and spirals are functions of
a and the angles; t_f* only scales with 1 / v_p), and the learners act by headings at top speed.

A model trained with a draw records `"game_parameters": true` in its `corner_tracking` metadata
(`training.sb3.loop`); `training.sb3.model_files` rebuilds its 13-entry observation space from
that, and the training's evaluations, `training.evaluation.evaluate` and the score cards feed it
the observation of the very game each start is played in (`GameSeeingPlayer` and `seeing_game`
of `training.players.model_players`). Models without the entry play the 10 numbers as before.
Not yet: such a model as an opponent in a training pool or in self-play
(`training.players.registry.OpponentPool` feeds its players the 10 numbers: refused by name where
games are drawn, by SB3's shape check elsewhere).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, TypeVar

import gymnasium
import numpy as np
from numpy.typing import ArrayLike

from corner_env import GameConfig
from policies.starts import WinnableRule, draw_winnable_starts

SEES_GAME = "game_parameters"  # the key of a model's `corner_tracking` metadata
GAME_PARAMETERS = 3  # entries the observation gains: cos, sin of the corner angle, v_e / v_p
# The parameters a game draw may vary, in the order they are drawn (a fixed order: same seed,
# same games). The pursuer's speed stays the base game's: a is what the learner sees.
DRAWN = ("corner_angle", "evader_speed")
# Games tried at an episode's start before giving up, where a drawn game has no winnable start.
MAX_GAME_DRAWS = 100

Game = TypeVar("Game", bound=GameConfig)


def game_parameters(config: GameConfig) -> np.ndarray:
    """The entries the observation gains in `config`'s game, (3,) float32 (module table)."""
    return np.array(
        (math.cos(config.corner_angle), math.sin(config.corner_angle), config.speed_ratio),
        dtype=np.float32,
    )


def observe_game(observation: ArrayLike, parameters: ArrayLike) -> np.ndarray:
    """The observation (n, 10) or (10,) followed by the game's parameters: those of one game, (3,),
    or one row per game, (n, 3) (`game_parameters`); float32."""
    observation = np.asarray(observation, dtype=np.float32)
    parameters = np.asarray(parameters, dtype=np.float32)
    rows = np.broadcast_to(parameters, (*observation.shape[:-1], GAME_PARAMETERS))
    return np.concatenate([observation, rows], axis=-1)


def game_observation_space(space: gymnasium.spaces.Box) -> gymnasium.spaces.Box:
    """`space` (a game's observation) with the game's parameters' entries appended."""
    low = np.concatenate([space.low, np.array([-1.0, 0.0, 0.0], dtype=np.float32)])
    high = np.concatenate([space.high, np.array([1.0, 1.0, np.inf], dtype=np.float32)])
    return gymnasium.spaces.Box(low, high, dtype=np.float32)


def sees_game(metadata: dict[str, Any] | None) -> bool:
    """Whether a model with this `corner_tracking` metadata was trained on the game's parameters."""
    return bool((metadata or {}).get(SEES_GAME, False))


def _range(name: str, value: object) -> tuple[float, float] | None:
    """`value` as a (low, high) range of GameConfig's field `name`, or None; ValueError naming the
    argument (`name`_range) and what it accepts."""
    if value is None:
        return None
    allowed = f"{name}_range must be a pair (low, high) with low <= high, both valid {name}s"
    if isinstance(value, str | bytes):
        raise ValueError(f"{allowed}, got {value!r}")
    try:
        low, high = value  # type: ignore[misc]
        ends = tuple(getattr(GameConfig(**{name: end}), name) for end in (low, high))
    except (TypeError, ValueError) as err:
        raise ValueError(f"{allowed}, got {value!r} ({err})") from None
    if not ends[0] <= ends[1]:
        raise ValueError(f"{allowed}, got {value!r}: low > high")
    return ends


@dataclass(frozen=True)
class GameDraw:
    """Ranges to draw each episode's game from, uniformly; a parameter without one stays the
    base game's. ValueError (naming `corner_angle_range` or `evader_speed_range`) for a range
    that is no (low, high) pair of values `GameConfig` accepts, or for no range at all."""

    corner_angle: tuple[float, float] | None = None
    """[low, high] radians, within GameConfig's [0.001, pi - 0.001]."""
    evader_speed: tuple[float, float] | None = None
    """[low, high] length units per second, within GameConfig's SPEED_RANGE."""

    def __post_init__(self) -> None:
        for name in DRAWN:
            object.__setattr__(self, name, _range(name, getattr(self, name)))
        if all(getattr(self, name) is None for name in DRAWN):
            raise ValueError("a game draw needs corner_angle_range or evader_speed_range")

    def draw(self, rng: np.random.Generator, base: Game) -> Game:
        """`base` (a GameConfig or a subclass, such as GameArgs) with each ranged parameter drawn
        from `rng`, in the order of DRAWN."""
        drawn = {}
        for name in DRAWN:
            bounds = getattr(self, name)
            if bounds is not None:
                drawn[name] = float(rng.uniform(*bounds))
        return replace(base, **drawn)


class DrawnGameStarts:
    """The start sampler of drawn games, for the vector envs of `corner_env.vector` (their
    `starts`): each game that (re)starts draws its game from `draw` (`GameDraw.draw` of `base`),
    then its start by `rule` in that game (`draw_winnable_starts`; None leaves the start to the
    game batch's own draw in that game), and `configs(games)` tells the vector env the games
    drawn. A drawn game in which the rule finds no start is drawn again.

    Game g draws from a generator of its own, seeded seed + g (at construction, and again by
    `draw(..., seed=s)` with s + g), so the same seed gives the same games and starts on the
    pymunk env's game batch and on the engine. A draw that fails changes nothing.
    """

    def __init__(
        self,
        draw: GameDraw,
        base: GameConfig,
        n_games: int,
        rule: WinnableRule | None,
        *,
        seed: int | None = None,
    ) -> None:
        if isinstance(n_games, bool) or not isinstance(n_games, int) or n_games < 1:
            raise ValueError(f"n_games must be a whole number >= 1, got {n_games!r}")
        self.game_draw = draw
        self.base = base
        self.rule = rule
        self.n_games = n_games
        self._rngs = self._generators(seed)
        self._configs = [base] * n_games

    def _generators(self, seed: int | None) -> list[np.random.Generator]:
        return [
            np.random.default_rng(None if seed is None else seed + g) for g in range(self.n_games)
        ]

    def draw(
        self, games: np.ndarray, seed: int | None = None
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(pursuers, evaders), (k, 2) each, for the k games `games` in the games they now play
        (`configs`), or (None, None) without a rule; `seed` first reseeds every game's
        generator."""
        games = np.asarray(games, dtype=np.int64)
        rngs = self._rngs if seed is None else self._generators(seed)
        states = [rng.bit_generator.state for rng in rngs]
        pursuers, evaders = np.empty((games.size, 2)), np.empty((games.size, 2))
        drawn = []
        try:
            for k, game in enumerate(games.tolist()):
                config, start = self._draw_one(rngs[game])
                drawn.append(config)
                if start is not None:
                    pursuers[k], evaders[k] = start
        except ValueError:
            for rng, state in zip(rngs, states, strict=True):
                rng.bit_generator.state = state
            raise
        self._rngs = rngs
        for game, config in zip(games.tolist(), drawn, strict=True):
            self._configs[game] = config
        return (None, None) if self.rule is None else (pursuers, evaders)

    def _draw_one(
        self, rng: np.random.Generator
    ) -> tuple[GameConfig, tuple[np.ndarray, np.ndarray] | None]:
        for _ in range(MAX_GAME_DRAWS):
            config = self.game_draw.draw(rng, self.base)
            if self.rule is None:
                return config, None
            try:
                pursuers, evaders, _ = draw_winnable_starts([rng], config, self.rule)
            except ValueError:
                continue  # no start by the rule in this game (the pursuer wins everywhere)
            return config, (pursuers[0], evaders[0])
        raise ValueError(
            f"no game of {self.game_draw} with a start by the start rule in {MAX_GAME_DRAWS} draws"
        )

    def configs(self, games: np.ndarray) -> list[GameConfig]:
        """The game each of `games` plays since its last start."""
        return [self._configs[game] for game in np.asarray(games, dtype=np.int64).tolist()]
