"""Players by name: scripted and learned pursuers and evaders, and pools of opponents.

Players are named by a *spec*, one string:

| spec                | role    | player                                                        |
|---------------------|---------|---------------------------------------------------------------|
| `analytic`          | pursuer | `DominantPursuer`, open loop (the paper's form)               |
| `analytic_feedback` | pursuer | `DominantPursuer(feedback=True)`, re-plans every step         |
| `star_seeking`      | pursuer | `corner_env.StarSeekingPursuer`                               |
| `plan_aware`        | evader  | `PlanAwareEvader`, the worst case for the open-loop pursuer   |
| `shadow_seeking`    | evader  | `ShadowSeekingEvader`                                         |
| `corner_rush`       | evader  | `corner_env.CornerRushEvader`                                 |
| `random`            | evader  | `RandomEvader` (seeded)                                       |
| a path to a `.zip`  | either  | a saved stable-baselines3 model, acting deterministically     |
| a `.rllib.json`     | either  | an exported RLlib module (`training.rllib.players`), the same |

A learned model saved by these scripts carries a `corner_tracking` attribute (SB3 saves and restores
a model's public attributes): its role, its algorithm and whether its actions are headings.
`batched_player` gives a spec's player for many games at once (the batched engine's opponents; a
saved model plays all games with one pass of its network per step), and `batched_pool` a pool of
them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from corner_env import CornerRushEvader, GameConfig, Role, StarSeekingPursuer
from corner_env.geometry import reflect_across_bisector
from policies import DominantPursuer, PlanAwareEvader, RandomEvader, ShadowSeekingEvader
from training.layers.wrappers import as_heading, to_canonical
from training.sb3.model_files import load_model, model_algorithm, model_metadata, read_model_data

RLLIB_SUFFIX = ".rllib.json"  # an exported RLlib module's spec (`training.rllib.players`)


PURSUER_SPECS: dict[str, Callable[[GameConfig, int], Any]] = {
    "analytic": lambda config, seed: DominantPursuer(config),
    "analytic_feedback": lambda config, seed: DominantPursuer(config, feedback=True),
    "star_seeking": lambda config, seed: StarSeekingPursuer(config),
}


EVADER_SPECS: dict[str, Callable[[GameConfig, int], Any]] = {
    "plan_aware": lambda config, seed: PlanAwareEvader(config),
    "shadow_seeking": lambda config, seed: ShadowSeekingEvader(config),
    "corner_rush": lambda config, seed: CornerRushEvader(config),
    "random": lambda config, seed: RandomEvader(config, seed=seed),
}


# The scripted evaders a pursuer is judged against (its worst ratio is taken over these).
EVADER_SUITE: tuple[str, ...] = tuple(EVADER_SPECS)


class PolicyPlayer:
    """A live SB3 model as a player: `act(observation)` is its deterministic action.

    How the model acts is read from its `corner_tracking` attribute (set by `training.sb3.loop` and
    saved with it): heading actions are scaled to top speed, and a model trained in the canonical
    frame (`CanonicalFrame`) gets the observation brought there and its action reflected back,
    which needs the game's `corner_angle`.
    """

    def __init__(self, model: Any, corner_angle: float | None = None) -> None:
        self._corner_angle = corner_angle
        self._model = None
        self._heading = self._canonical = False
        if model is not None:
            self._adopt(model)

    def _adopt(self, model: Any) -> None:
        meta = getattr(model, "corner_tracking", None) or {}
        canonical = bool(meta.get("canonical_frame", False))
        if canonical and self._corner_angle is None:
            raise ValueError(
                f"{self._name()} plays in the canonical frame: give the game's corner_angle"
            )
        self._model = model
        self._heading = bool(meta.get("heading_actions", False))
        self._canonical = canonical

    def _name(self) -> str:
        return "the model"

    def reset(self) -> None:
        """Nothing to forget: the policy is a function of the observation."""

    def act(self, observation: ArrayLike) -> np.ndarray:
        observation = np.asarray(observation, np.float32)
        mirrored = False
        if self._canonical:
            observation, mirrored = to_canonical(observation, self._corner_angle)
        action, _ = self._model.predict(observation, deterministic=True)
        action = as_heading(action) if self._heading else np.asarray(action, np.float32)
        if mirrored:
            action = reflect_across_bisector(action, self._corner_angle).astype(np.float32)
        return action

    def __call__(self, observation: ArrayLike) -> np.ndarray:
        return self.act(observation)

    def actions(self, observations: ArrayLike) -> np.ndarray:
        """`act` of every row of `observations` ((N, 10)), with one `predict` for them all.

        Each row gets `act`'s decisions (frame, reflection back, heading), but the network's
        float32 arithmetic on N rows at once is not that on one row: the actions agree with
        `act`'s to a few float32 steps (measured: 3e-9 for a PPO policy, 1.2e-7 for SAC's
        squashed mean), not bit for bit.
        """
        observations = np.asarray(observations, np.float32)
        if observations.ndim != 2 or observations.shape[1] != 10:
            raise ValueError(f"observations must have shape (N, 10), got {observations.shape}")
        mirrored = np.zeros(len(observations), dtype=bool)
        if self._canonical:
            observations, mirrored = to_canonical(observations, self._corner_angle)
        actions, _ = self._model.predict(observations, deterministic=True)
        actions = np.asarray(actions, np.float32)
        if self._heading:
            actions = as_heading(actions)
        if mirrored.any():
            actions[mirrored] = reflect_across_bisector(actions[mirrored], self._corner_angle)
        return actions


class ModelPlayer(PolicyPlayer):
    """A saved SB3 model as a player: `act(observation)` is its deterministic action.

    The model loads on first use, so that a player handed to a subprocess env is pickled as a path.
    """

    def __init__(
        self, path: str | Path, role: Role | None = None, corner_angle: float | None = None
    ) -> None:
        self.path = Path(path)
        # Fail now, not in a subprocess, when the file is no model or another role's.
        model_algorithm(self.path)
        saved_role = model_metadata(read_model_data(self.path)).get("role")
        if role is not None and saved_role is not None and saved_role != role:
            raise ValueError(
                f"{str(self.path)!r} was trained as the {saved_role}, not as the {role}"
            )
        self.role = role
        super().__init__(None, corner_angle)

    def _load(self) -> None:
        self._adopt(load_model(self.path))

    def _name(self) -> str:
        return repr(str(self.path))

    def act(self, observation: ArrayLike) -> np.ndarray:
        if self._model is None:
            self._load()
        return super().act(observation)

    def actions(self, observations: ArrayLike) -> np.ndarray:
        if self._model is None:
            self._load()
        return super().actions(observations)

    def __getstate__(self) -> dict[str, Any]:
        # Subprocess envs get the path only; each loads its own copy of the network.
        return {**self.__dict__, "_model": None}


def is_model_spec(spec: str) -> bool:
    """Whether `spec` names a saved model (a path ending in .zip) rather than a scripted player."""
    return spec.endswith(".zip")


def is_rllib_spec(spec: str) -> bool:
    """Whether `spec` names an exported RLlib module (a path ending in .rllib.json)."""
    return spec.endswith(RLLIB_SUFFIX)


def check_spec(spec: str, role: Role) -> str:
    """`spec` itself, or ValueError saying which names a `role` player may have."""
    names = PURSUER_SPECS if role == "pursuer" else EVADER_SPECS
    if spec in names:
        return spec
    if is_model_spec(spec):
        ModelPlayer(spec, role)
        # The whole model, so that a file that cannot load fails here, before anything is written.
        load_model(spec)
        return spec
    if is_rllib_spec(spec):
        from training.rllib.players import RLlibPlayer  # torch is imported only where needed

        RLlibPlayer(spec, role)  # reads and checks the whole export, weights-only
        return spec
    raise ValueError(
        f"{role} must be one of {sorted(names)}, a path to a saved model (.zip) or an exported "
        f"RLlib module ({RLLIB_SUFFIX}), got {spec!r}"
    )


def make_player(spec: str, role: Role, config: GameConfig, seed: int = 0) -> Any:
    """The player named by `spec` (see the module docstring) playing `role` in `config`'s game."""
    check_spec(spec, role)
    if is_model_spec(spec):
        return ModelPlayer(spec, role, config.corner_angle)
    if is_rllib_spec(spec):
        from training.rllib.players import RLlibPlayer

        return RLlibPlayer(spec, role)
    names = PURSUER_SPECS if role == "pursuer" else EVADER_SPECS
    return names[spec](config, seed)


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


class BatchedPolicyPlayer:
    """A model's player (`PolicyPlayer`, `ModelPlayer`, `training.rllib.players.RLlibPlayer`)
    in many games at once, a batched player of `corner_env.vector`: one pass of the network on
    all the games' observations per step (the player's `actions`: each game played as
    `player.act` plays it, to a few float32 steps).

    The policy is a function of the observation, so it has nothing to reset and plays any rows
    it is given: `act` takes the observations of all games or of some (an `OpponentPool`'s).
    """

    def __init__(self, player: Any) -> None:
        if not callable(getattr(player, "actions", None)):
            raise TypeError(
                f"player must have actions(observations) (a PolicyPlayer, ModelPlayer or "
                f"RLlibPlayer), got {player!r}"
            )
        self.player = player

    def reset(self, games: np.ndarray, observations: np.ndarray) -> None:
        """Nothing to forget."""

    def act(self, observations: ArrayLike) -> np.ndarray:
        return self.player.actions(observations)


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
    from corner_env.vector import PerGamePlayers
    from policies import batched_players

    check_spec(spec, role)
    _check_n_games(n_games)
    twins = {
        "analytic": batched_players.BatchedDominantPursuer,
        "plan_aware": batched_players.BatchedPlanAwareEvader,
        "corner_rush": batched_players.BatchedCornerRushEvader,
    }
    if spec in twins:
        return twins[spec](config, n_games)
    if spec == "random":
        return batched_players.BatchedRandomEvader(config, n_games, seeds=seed + np.arange(n_games))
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
        if observations.shape != (self.n_games, 10):
            raise ValueError(
                f"observations must have shape ({self.n_games}, 10), got {observations.shape}"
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
    from corner_env.vector import PerGamePlayers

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
