"""Learned players: SB3 models, live or saved, acting deterministically, for one game or many at
once, and a model trained on the game's parameters fed them. `load_player` plays any saved model
in a game, its parameters included."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from corner_env import GameConfig, Role, check_role
from corner_env.geometry import reflect_across_bisector
from corner_env.rules import OBSERVATION_SIZE
from training.layers.game_randomisation import game_parameters, observe_game, sees_game
from training.layers.wrappers import as_heading, to_canonical
from training.players.specs import is_model_spec
from training.sb3.model_files import load_model, model_algorithm, model_metadata, read_model_data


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
        self.sees_game = False
        """Whether the model was trained on the game's parameters (`GameSeeingPlayer` feeds
        them)."""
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
        self.sees_game = sees_game(meta)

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
        """`act` of every row of `observations` (one game a row), with one `predict` for them all.

        Each row gets `act`'s decisions (frame, reflection back, heading), but the network's
        float32 arithmetic on N rows at once is not that on one row: the actions agree with
        `act`'s to a few float32 steps (measured: 3e-9 for a PPO policy, 1.2e-7 for SAC's
        squashed mean), not bit for bit.
        """
        observations = np.asarray(observations, np.float32)
        if observations.ndim != 2 or observations.shape[1] != OBSERVATION_SIZE:
            raise ValueError(
                f"observations must have shape (N, {OBSERVATION_SIZE}), got {observations.shape}"
            )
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

    def load(self) -> None:
        """Load the model now (else at the first action), so that a file that cannot load fails
        here."""
        self._adopt(load_model(self.path))

    def _name(self) -> str:
        return repr(str(self.path))

    def act(self, observation: ArrayLike) -> np.ndarray:
        if self._model is None:
            self.load()
        shape, expected = np.shape(observation), self._model.observation_space.shape
        if shape != expected:
            # Else SB3's "Unexpected observation shape", which does not say what is missing.
            advice = (
                ": it was trained on the game's parameters, which follow the env's observation; "
                "play it with training.load_player(path, role, config)"
                if self.sees_game
                else ""
            )
            raise ValueError(
                f"{self._name()} takes observations of shape {expected}, got {shape}{advice}"
            )
        return super().act(observation)

    def actions(self, observations: ArrayLike) -> np.ndarray:
        if self._model is None:
            self.load()
        return super().actions(observations)

    def __getstate__(self) -> dict[str, Any]:
        # Subprocess envs get the path only; each loads its own copy of the network.
        return {**self.__dict__, "_model": None}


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


def spec_sees_game(spec: str) -> bool:
    """Whether the player spec names a saved SB3 model trained on the game's parameters (the zip's
    JSON is read; nothing in it runs)."""
    return is_model_spec(spec) and sees_game(model_metadata(read_model_data(spec)))


class GameSeeingPlayer:
    """A player of a model trained on the game's parameters, in the game `config`: it hands the
    model the observation followed by `game_parameters(config)`."""

    def __init__(self, player: Any, config: GameConfig) -> None:
        self.player = player
        self.config = config
        self._parameters = game_parameters(config)

    def reset(self) -> None:
        reset = getattr(self.player, "reset", None)
        if callable(reset):
            reset()

    def act(self, observation: ArrayLike) -> np.ndarray:
        return self.player.act(observe_game(observation, self._parameters))

    def __call__(self, observation: ArrayLike) -> np.ndarray:
        return self.act(observation)


def seeing_game(player: Any, spec: str, config: GameConfig) -> Any:
    """The player of `spec` as it must play `config`'s game: wrapped in `GameSeeingPlayer` where
    `spec` is a model trained on the game's parameters, else `player` itself."""
    return GameSeeingPlayer(player, config) if spec_sees_game(spec) else player


def load_player(path: str | Path, role: Role, config: GameConfig) -> ModelPlayer | GameSeeingPlayer:
    """The saved SB3 model at `path` (a `models/` zip or one the training scripts saved) as the
    `role` player of `config`'s game: `act(observation)` takes the parallel env's observation of
    `role` and returns the model's deterministic action; `reset()` starts an episode.

    The model loads here, through `training.sb3.model_files.load_model`, which unpickles nothing
    from the file. How it was trained is read from its metadata: the game's corner angle brings
    the observation to the canonical frame where it played there, and a model trained on drawn
    games is handed the observation followed by `config`'s parameters (`GameSeeingPlayer`). The
    player pickles as its path (a subprocess env loads its own copy).

    ValueError for a `role` that is neither "pursuer" nor "evader", a file that is no model or
    cannot load safely, and a model trained as the other role (naming both).
    """
    check_role(role)
    player = ModelPlayer(path, role, config.corner_angle)
    player.load()
    return GameSeeingPlayer(player, config) if player.sees_game else player
