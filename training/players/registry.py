"""Players by name: scripted and learned pursuers and evaders, and pools of opponents.

Players are named by a *spec*, one string: a name of `SCRIPTED_PLAYERS` (each with its role, what
it is, and how to build it for one game and, where a batched twin exists in
`policies.batched_players`, for many games at once), the path of a saved stable-baselines3 model
(`.zip`, acting deterministically: `training.players.model_players`) or of an exported RLlib
module (`.rllib.json`, `training.rllib.players`). A new scripted player is one entry of
`SCRIPTED_PLAYERS`; it joins no opponent list by itself (the score cards' suites and the
training scripts' defaults name theirs).

A learned model saved by these scripts carries a `corner_tracking` attribute (SB3 saves and restores
a model's public attributes): its role, its algorithm and whether its actions are headings.
`batched_player` gives a spec's player for many games at once (the batched engine's opponents; a
saved model plays all games with one pass of its network per step), and `batched_pool` a pool of
them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from corner_env import CornerRushEvader, GameConfig, Role, StarSeekingPursuer
from corner_env.rules import OBSERVATION_SIZE
from corner_env.vector import PerGamePlayers
from policies import DominantPursuer, PlanAwareEvader, RandomEvader, ShadowSeekingEvader
from policies.batched_players import (
    BatchedCornerRushEvader,
    BatchedDominantPursuer,
    BatchedPlanAwareEvader,
    BatchedRandomEvader,
)
from training.players.model_players import BatchedPolicyPlayer, ModelPlayer
from training.players.specs import RLLIB_SUFFIX, is_model_spec, is_rllib_spec
from training.sb3.model_files import load_model


@dataclass(frozen=True)
class ScriptedPlayer:
    """A scripted player: its role, what it is, and how to build it."""

    role: Role
    summary: str
    """What the player is, in a few words."""
    build: Callable[[GameConfig, int], Any]
    """The player in one game: `build(config, seed)`."""
    build_batched: Callable[[GameConfig, int, int], Any] | None = None
    """Its batched twin in many games at once, `build_batched(config, n_games, seed)` (game g's
    seeded as `build(config, seed + g)`), or None: then `batched_player` plays one `build` per
    game."""


SCRIPTED_PLAYERS: dict[str, ScriptedPlayer] = {
    "analytic": ScriptedPlayer(
        "pursuer",
        "`DominantPursuer`, open loop (the paper's form)",
        lambda config, seed: DominantPursuer(config),
        lambda config, n_games, seed: BatchedDominantPursuer(config, n_games),
    ),
    "analytic_feedback": ScriptedPlayer(
        "pursuer",
        "`DominantPursuer(feedback=True)`, re-plans every step",
        lambda config, seed: DominantPursuer(config, feedback=True),
    ),
    "star_seeking": ScriptedPlayer(
        "pursuer",
        "`corner_env.StarSeekingPursuer`",
        lambda config, seed: StarSeekingPursuer(config),
    ),
    "plan_aware": ScriptedPlayer(
        "evader",
        "`PlanAwareEvader`, the worst case for the open-loop pursuer",
        lambda config, seed: PlanAwareEvader(config),
        lambda config, n_games, seed: BatchedPlanAwareEvader(config, n_games),
    ),
    "shadow_seeking": ScriptedPlayer(
        "evader",
        "`ShadowSeekingEvader`",
        lambda config, seed: ShadowSeekingEvader(config),
    ),
    "corner_rush": ScriptedPlayer(
        "evader",
        "`corner_env.CornerRushEvader`",
        lambda config, seed: CornerRushEvader(config),
        lambda config, n_games, seed: BatchedCornerRushEvader(config, n_games),
    ),
    "random": ScriptedPlayer(
        "evader",
        "`RandomEvader` (seeded)",
        lambda config, seed: RandomEvader(config, seed=seed),
        lambda config, n_games, seed: BatchedRandomEvader(
            config, n_games, seeds=seed + np.arange(n_games)
        ),
    ),
}

# The scripted evaders a pursuer trains against and is evaluated against by default (its worst
# ratio is taken over these). Named here, not taken from SCRIPTED_PLAYERS, so that a new scripted
# evader changes no default.
DEFAULT_EVADERS: tuple[str, ...] = ("plan_aware", "shadow_seeking", "corner_rush", "random")


def scripted_names(role: Role) -> list[str]:
    """The names of the scripted players of `role`, sorted."""
    return sorted(name for name, player in SCRIPTED_PLAYERS.items() if player.role == role)


def check_spec(spec: str, role: Role) -> str:
    """`spec` itself, or ValueError saying which names a `role` player may have."""
    names = scripted_names(role)
    if spec in names:
        return spec
    if is_model_spec(spec):
        ModelPlayer(spec, role)
        # The whole model, so that a file that cannot load fails here, before anything is written.
        load_model(spec)
        return spec
    if is_rllib_spec(spec):
        # Lazily: it imports torch, which a command that plays scripted players never needs.
        from training.rllib.players import RLlibPlayer

        RLlibPlayer(spec, role)  # reads and checks the whole export, weights-only
        return spec
    raise ValueError(
        f"{role} must be one of {names}, a path to a saved model (.zip) or an exported "
        f"RLlib module ({RLLIB_SUFFIX}), got {spec!r}"
    )


def make_player(spec: str, role: Role, config: GameConfig, seed: int = 0) -> Any:
    """The player named by `spec` (see the module docstring) playing `role` in `config`'s game.
    A saved model's player acts on the observation it is handed: one trained on the game's
    parameters needs them after it (`seeing_game`; `load_player` does both)."""
    check_spec(spec, role)
    if is_model_spec(spec):
        return ModelPlayer(spec, role, config.corner_angle)
    if is_rllib_spec(spec):
        from training.rllib.players import RLlibPlayer  # lazily, as in check_spec: torch

        return RLlibPlayer(spec, role)
    return SCRIPTED_PLAYERS[spec].build(config, seed)


class OpponentPool:
    """Several opponents, one drawn (uniformly, from its own generator) at every episode's start."""

    def __init__(self, specs: Sequence[str], role: Role, config: GameConfig, seed: int = 0) -> None:
        if not specs:
            raise ValueError("an opponent pool needs at least one opponent")
        self.specs = tuple(specs)
        self.players = [make_player(s, role, config, seed + k) for k, s in enumerate(self.specs)]
        self._rng = np.random.default_rng(seed)
        self.current = 0

    def reset(self) -> None:
        """Draw the opponent of the coming episode and reset it."""
        self.current = int(self._rng.integers(len(self.players)))
        reset = getattr(self.players[self.current], "reset", None)
        if callable(reset):
            reset()

    def act(self, observation: ArrayLike) -> np.ndarray:
        return np.asarray(self.players[self.current].act(observation), np.float32)


def _check_n_games(n_games: int) -> int:
    if isinstance(n_games, bool) or not isinstance(n_games, int) or n_games < 1:
        raise ValueError(f"n_games must be a whole number >= 1, got {n_games!r}")
    return n_games


def batched_player(spec: str, role: Role, config: GameConfig, n_games: int, seed: int) -> Any:
    """The player named by `spec` in `n_games` games at once (`corner_env.vector`'s opponents):
    its batched twin where `policies.batched_players` has one, a saved SB3 model or RLlib
    export with one pass of its network per step for all games (`BatchedPolicyPlayer`), else one
    `make_player` per game.
    Game g's random evader is seeded seed + g, as env g's of `make_vec_env`."""
    check_spec(spec, role)
    _check_n_games(n_games)
    scripted = SCRIPTED_PLAYERS.get(spec)
    if scripted is not None and scripted.build_batched is not None:
        return scripted.build_batched(config, n_games, seed)
    if is_model_spec(spec) or is_rllib_spec(spec):
        return BatchedPolicyPlayer(make_player(spec, role, config, seed))
    return PerGamePlayers(lambda: make_player(spec, role, config, seed), n_games)


class BatchedOpponentPool:
    """`OpponentPool` in each of `n_games` games at once: game g draws its opponent at each of
    its starts, uniformly, from its own generator seeded seed + g, and member k plays it as
    `batched_player(specs[k], role, config, n_games, seed + k)`, so that game g's opponents and
    their draws are those of env g of `make_vec_env` (an `OpponentPool(specs, role, config,
    seed + g)`, whose member k is seeded seed + g + k).

    `act` asks each member for the games it plays only. A member resets only in the games that
    drew it, except that each member resets once in every game, at that game's first start:
    members that act on all games at once (`policies.batched_players`) need every game started,
    and their actions in games they do not play are dropped.
    """

    def __init__(
        self, specs: Sequence[str], role: Role, config: GameConfig, n_games: int, seed: int
    ) -> None:
        if not specs:
            raise ValueError("an opponent pool needs at least one opponent")
        _check_n_games(n_games)
        self.specs = tuple(specs)
        self.members = [
            batched_player(spec, role, config, n_games, seed + k)
            for k, spec in enumerate(self.specs)
        ]
        self.n_games = n_games
        self._rngs = [np.random.default_rng(seed + game) for game in range(n_games)]
        self.current = np.full(n_games, -1, dtype=np.int64)  # each game's member, -1 before
        self._started = np.zeros((len(self.members), n_games), dtype=bool)

    def reset(self, games: ArrayLike, observations: ArrayLike) -> None:
        """Draw the opponent of each game in `games` (just started) and reset it there."""
        games = np.asarray(games, dtype=np.int64)
        for game in games:
            self.current[game] = int(self._rngs[game].integers(len(self.members)))
        for k, member in enumerate(self.members):
            ready = games[(self.current[games] == k) | ~self._started[k, games]]
            reset = getattr(member, "reset", None)
            if callable(reset) and ready.size:
                reset(ready, observations)
            self._started[k, ready] = True

    def act(self, observations: ArrayLike) -> np.ndarray:
        observations = np.asarray(observations, np.float32)
        if observations.shape != (self.n_games, OBSERVATION_SIZE):
            raise ValueError(
                f"observations must have shape ({self.n_games}, {OBSERVATION_SIZE}), "
                f"got {observations.shape}"
            )
        if (self.current < 0).any():
            game = int(np.flatnonzero(self.current < 0)[0])
            raise ValueError(f"game {game} has not started: call reset(games, observations)")
        actions = np.zeros((self.n_games, 2), dtype=np.float32)
        for k, member in enumerate(self.members):
            games = np.flatnonzero(self.current == k)
            if games.size:
                actions[games] = _member_actions(member, games, observations)
        return actions


def _member_actions(member: Any, games: np.ndarray, observations: np.ndarray) -> np.ndarray:
    """A pool member's actions in `games`, from all games' observations: a model on those rows,
    one player per game on those games only, any other batched player on all games."""
    if isinstance(member, BatchedPolicyPlayer):
        return member.act(observations[games])
    if isinstance(member, PerGamePlayers):
        actions = []
        for game in games:
            player = member.players[game]  # a player of the project or a callable
            actions.append(getattr(player, "act", player)(observations[game]))
        return np.array(actions)
    return np.asarray(member.act(observations))[games]


def batched_pool(
    specs: Sequence[str], role: Role, config: GameConfig, n_games: int, seed: int
) -> Any:
    """The opponents `specs` in `n_games` games at once: `batched_player` of the one spec, or a
    `BatchedOpponentPool` of several (each game draws its own at each start)."""
    if len(specs) == 1:
        return batched_player(specs[0], role, config, n_games, seed)
    return BatchedOpponentPool(specs, role, config, n_games, seed)
