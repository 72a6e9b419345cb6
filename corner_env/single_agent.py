"""A single-agent Gymnasium view of the game: one role learns, a given policy plays the other."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, Protocol, runtime_checkable

import cloudpickle
import gymnasium
import numpy as np
from gymnasium.utils import EzPickle
from numpy.typing import ArrayLike

from corner_env.config import GameConfig
from corner_env.corner_tracking import raw_env
from corner_env.rules import EVADER, PURSUER, Role, check_role, other_role
from corner_env.scripted import CornerRushEvader, StarSeekingPursuer
from corner_env.starts import START_REDRAWS, StartSampler


@runtime_checkable
class Actor(Protocol):
    """A policy object: `act(observation) -> action`; an optional `reset()` starts an episode."""

    def act(self, observation: np.ndarray) -> ArrayLike: ...


Opponent = Callable[[np.ndarray], ArrayLike] | Actor


class SingleAgentEnv(gymnasium.Env, EzPickle):
    """The corner tracking game seen by one role, with `opponent` playing the other.

    `role` is "pursuer" or "evader". `opponent` is a callable from observation to action, or an
    object with `act(observation)`; if it has a `reset()` method, that is called at the start of
    every episode, before its first action. Left as None, the opponent is a scripted player built
    for this game: `StarSeekingPursuer` against a learning evader, `CornerRushEvader` against a
    learning pursuer. The game's parameters come as keyword arguments (those of `raw_env`) or as
    `config=GameConfig(...)`, not both.

    `starts` says where episodes start. "env" (the default): the env's start distribution, from
    most of which the pursuer wins whatever the evader does (a learning evader mostly sees -20).
    Or a start sampler (`corner_env.starts.StartSampler`: `draw_start(rng, config) -> (pursuer,
    evader)`, drawn from the view's generator), such as `policies.WinnableStarts`, which keeps
    the starts the learning role wins with optimal play: `gymnasium.make(
    "corner_env/CornerTrackingEvader-v1", starts=WinnableStarts("evader"))`. A start the env
    refuses (a grazing line of sight) is drawn again. Either way `reset(seed=s)` draws the same
    starts again, and starts given in `reset`'s options are played as they are.

    Spaces, observations, rewards and `reset(seed, options)` are the parallel env's for `role`.
    A line of sight that breaks or a pursuer entering S* is `terminated`; the horizon is
    `truncated`. A pickle or a deep copy goes on with the episode; the opponent travels by
    cloudpickle, so a lambda is fine.
    """

    metadata = {"render_modes": raw_env.metadata["render_modes"], "render_fps": 20}  # noqa: RUF012

    def __init__(
        self,
        role: Role,
        opponent: Opponent | None = None,
        *,
        config: GameConfig | None = None,
        render_mode: str | None = None,
        starts: Literal["env"] | StartSampler = "env",
        **game_kwargs: Any,
    ) -> None:
        EzPickle.__init__(
            self,
            role,
            opponent,
            config=config,
            render_mode=render_mode,
            starts=starts,
            **game_kwargs,
        )
        check_role(role)
        if not (isinstance(starts, str) and starts == "env") and not isinstance(
            starts, StartSampler
        ):
            batched = callable(getattr(starts, "draw", None))
            raise ValueError(
                f"starts must be 'env' or a start sampler with draw_start(rng, config) -> "
                f"(pursuer, evader), got {starts!r}"
                + (" (a sampler of N games' starts, for the vector envs)" if batched else "")
            )
        self.starts = starts
        if config is not None and game_kwargs:
            raise ValueError(
                f"give the game's parameters either as config or as keyword arguments, not both "
                f"(got config and {sorted(game_kwargs)})"
            )
        if config is not None and not isinstance(config, GameConfig):
            raise ValueError(f"config must be a GameConfig, got {config!r}")
        self.game = (
            raw_env.from_config(config, render_mode=render_mode)
            if config is not None
            else raw_env(**game_kwargs, render_mode=render_mode)
        )
        self.role = role
        self.opponent_role = other_role(role)
        if opponent is None:
            scripted = StarSeekingPursuer if self.opponent_role == PURSUER else CornerRushEvader
            opponent = scripted(self.game.config)
        self._opponent_act: Callable[[np.ndarray], ArrayLike]
        if isinstance(opponent, Actor):
            self._opponent_act = opponent.act
        elif callable(opponent):
            self._opponent_act = opponent
        else:
            raise ValueError(
                f"opponent must be a callable observation -> action or have an act(observation) "
                f"method, got {opponent!r}"
            )
        self.opponent = opponent
        self.observation_space = self.game.observation_space(role)
        self.action_space = self.game.action_space(role)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.game.metadata["render_fps"]}
        self._opponent_observation: np.ndarray | None = None

    @property
    def config(self) -> GameConfig:
        """The game's parameters."""
        return self.game.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; `options` may fix start positions, as in the parallel env."""
        super().reset(seed=seed)
        given = options is not None and (PURSUER in options or EVADER in options)
        if not isinstance(self.starts, str) and not given:
            observations, infos = self._reset_drawn(self.starts, seed, options or {})
        else:
            observations, infos = self.game.reset(seed=seed, options=options)
        reset_opponent = getattr(self.opponent, "reset", None)
        if callable(reset_opponent):
            reset_opponent()
        self._opponent_observation = observations[self.opponent_role]
        return observations[self.role], infos[self.role]

    def _reset_drawn(
        self, sampler: StartSampler, seed: int | None, options: dict[str, Any]
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Reset the game at the sampler's start, drawn from the view's generator."""
        for _ in range(START_REDRAWS):
            pursuer, evader = sampler.draw_start(self.np_random, self.config)
            try:
                return self.game.reset(
                    seed=seed, options={**options, PURSUER: pursuer, EVADER: evader}
                )
            except ValueError as error:  # the env's sight test refused a grazing line of sight
                refused = error
        raise ValueError(
            f"starts: the env refused {START_REDRAWS} starts of {sampler!r} in a row, the last: "
            f"{refused}"
        ) from refused

    def step(self, action: ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Play `action` for the learning role and the opponent's answer for the other."""
        if self._opponent_observation is None:
            raise ValueError("call reset() before step()")
        actions: dict[str, ArrayLike] = {
            self.role: action,
            self.opponent_role: self._opponent_act(self._opponent_observation),
        }
        observations, rewards, terminations, truncations, infos = self.game.step(actions)
        self._opponent_observation = observations[self.opponent_role]
        return (
            observations[self.role],
            rewards[self.role],
            terminations[self.role],
            truncations[self.role],
            infos[self.role],
        )

    def __getstate__(self) -> dict[str, Any]:
        """What a pickle or a deep copy keeps: the arguments, the opponent and the episode.

        The copy goes on with the episode (the game pickles its own). The opponent goes through
        cloudpickle (a Gymnasium dependency), so a lambda or a local function pickles too, as
        SubprocVecEnv and plain `pickle` users need; unpickling runs its code, as loading any
        pickle may.
        """
        return {
            "role": self.role,
            "opponent": cloudpickle.dumps(self.opponent),
            "kwargs": self._ezpickle_kwargs,
            "game": self.game,
            "opponent_observation": self._opponent_observation,
            "np_random": (self._np_random, self._np_random_seed),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild with the same arguments and opponent, then put the episode back."""
        SingleAgentEnv.__init__(
            self, state["role"], cloudpickle.loads(state["opponent"]), **state["kwargs"]
        )
        self.game = state["game"]
        self._opponent_observation = state["opponent_observation"]
        self._np_random, self._np_random_seed = state["np_random"]

    # Gymnasium types render() with a type variable no subclass can bind (RenderFrame).
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """Render the game (see `raw_env.render`)."""
        return self.game.render()

    def close(self) -> None:
        """Close the game's render window, if any."""
        self.game.close()


def single_agent_env(role: Role, **kwargs: Any) -> SingleAgentEnv:
    """`SingleAgentEnv(role, **kwargs)`: the entry point `gymnasium.make` builds the views with.

    A function, not the class: for a class `gymnasium.make` reads `render_modes` from its
    metadata and, given a render_mode not among them, calls string methods on it (`render_mode=1`
    gave an AttributeError). Through a function SingleAgentEnv gets the render_mode and refuses
    a bad one with a ValueError naming the allowed ones.
    """
    return SingleAgentEnv(role, **kwargs)
