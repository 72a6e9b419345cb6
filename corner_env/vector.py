"""Vector APIs on the batched engine: both roles at once, one role for Gymnasium, one for SB3.

Three faces of `corner_env.batched.BatchedGame`, each restarting a game as soon as it ends
("same-step" autoreset: the observation returned for an ended game is its new start's, and the
ended episode's last observation and info come in the infos):

| class                 | API                                      | actions in                 |
|-----------------------|------------------------------------------|----------------------------|
| `TwoRoleVectorEnv`    | both roles, dicts of arrays by role      | pursuer's and evader's     |
| `RoleVectorEnv`       | `gymnasium.vector.VectorEnv`, one role   | the learner's; an opponent |
|                       | (metadata["autoreset_mode"] = SAME_STEP) | plays the other            |
| `RoleVecEnv`          | `stable_baselines3` `VecEnv`, one role   | as RoleVectorEnv           |
|                       | (in `corner_env.vector_sb3`: needs SB3)  |                            |

An opponent is a *batched player*: `act(observations)` maps the (N, 10) observations to (N, 2)
actions, and `reset(games, observations)` (optional) is called with the indices of the games that
have just started and all games' observations, before its first action in them.
`PerGamePlayers` turns any single-game player of the project (`DominantPursuer`, the scripted
evaders, a callable) into one, a player per game; `policies.batched_players` has batched ones.

`gymnasium.make_vec("corner_env/CornerTrackingEvader-v1", num_envs=64)` (or the pursuer's id)
builds a `RoleVectorEnv` through `role_vector_env`, the ids' vector entry point, against the
single-agent view's scripted opponent.

Each plays its games in the batched engine, or with `engine=PymunkGames` in a pymunk env per game
(`corner_env.pymunk_games`, the same interface). The games start from the env's start
distribution, or from a *batched start sampler* given as `starts`
(`corner_env.starts.BatchedStartSampler`: `draw(games, seed)` gives the starts of the games that
(re)start), such as the winnable starts of `policies.BatchedWinnableStarts`.

>>> import numpy as np
>>> from corner_env import CornerRushEvader, GameConfig
>>> from corner_env.vector import PerGamePlayers, RoleVectorEnv
>>> envs = RoleVectorEnv("pursuer", PerGamePlayers(CornerRushEvader, 4), n_games=4, seed=0)
>>> observations, infos = envs.reset()
>>> observations.shape, envs.metadata["autoreset_mode"].value
((4, 10), 'SameStep')
>>> observations, rewards, terminations, truncations, infos = envs.step(np.zeros((4, 2)))
>>> rewards.tolist()
[0.05, 0.05, 0.05, 0.05]
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, Protocol, runtime_checkable

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode
from numpy.typing import ArrayLike

from corner_env.batched import BatchedGame
from corner_env.config import GameConfig
from corner_env.corner_tracking import raw_env
from corner_env.pymunk_games import GameBatch
from corner_env.rules import EVADER, OUTCOMES, PURSUER, Role, check_role, other_role
from corner_env.scripted import CornerRushEvader, StarSeekingPursuer
from corner_env.starts import START_REDRAWS, BatchedStartSampler

__all__ = [
    "BatchedPlayer",
    "PerGamePlayers",
    "RoleVectorEnv",
    "TwoRoleVectorEnv",
    "role_vector_env",
]


@runtime_checkable
class BatchedPlayer(Protocol):
    """A player of N games at once: (N, 10) observations to (N, 2) actions. A player built for
    a number of games says so in `n_games`, which a vector env then checks against its own."""

    def act(self, observations: np.ndarray) -> ArrayLike: ...


class PerGamePlayers:
    """A batched player made of one single-game player per game (any player of the project).

    `make_player(config)` builds one; it is called once per game with the games' `GameConfig`
    when `config` is given, else with none (`make_player()`), so a class such as
    `CornerRushEvader` or a `functools.partial` both do. Each player's `reset()` (if it has one)
    is called when its game starts; `act` calls every player on its game's observation, in
    Python: as fast as the players themselves, which is why `policies.batched_players` exists.
    """

    def __init__(
        self,
        make_player: Callable[..., Any],
        n_games: int,
        config: GameConfig | None = None,
    ) -> None:
        players = [
            make_player(config) if config is not None else make_player() for _ in range(n_games)
        ]
        self.players = players
        self.n_games = n_games
        self._acts = [player.act if hasattr(player, "act") else player for player in players]
        if not all(callable(act) for act in self._acts):
            raise ValueError(
                f"make_player must build players with act(observation) or callables, got "
                f"{players[0]!r}"
            )

    def reset(self, games: np.ndarray, observations: np.ndarray) -> None:
        for game in games:
            reset = getattr(self.players[game], "reset", None)
            if callable(reset):
                reset()

    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.array(
            [act(observation) for act, observation in zip(self._acts, observations, strict=True)],
            dtype=np.float64,
        )


def _reset_player(player: Any, games: np.ndarray, observations: np.ndarray) -> None:
    reset = getattr(player, "reset", None)
    if callable(reset) and games.size:
        reset(games, observations)


def _step_infos(games: GameBatch, indices: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The env's info entries as arrays, of all games or of `indices`."""
    pick = slice(None) if indices is None else indices
    return {
        "los": games.los[pick].copy(),
        "time": games.steps[pick] * games.config.dt,
        "outcome": np.array([OUTCOMES[code] for code in games.outcome[pick]], dtype=object),
        "pursuer_position": games.pursuer[pick].copy(),
        "evader_position": games.evader[pick].copy(),
    }


class TwoRoleVectorEnv:
    """N games for two learners (self-play, your own multi-agent code): both roles' actions in,
    both roles' observations, rewards and flags out, ended games restarted at once.

    `step(actions)` takes {"pursuer": (N, 2), "evader": (N, 2)} and returns `(observations,
    rewards, terminations, truncations, infos)`: observations and rewards are dicts by role of
    (N, 10) and (N,) arrays (the observation is the same for both roles, as in the env; the
    evader's reward is the negative of the pursuer's), the flags (N,) arrays for both roles, and
    infos a dict of arrays: "los", "time", "outcome", "pursuer_position", "evader_position" after
    the step, and for the games that ended "final_obs" ((N, 10), rows of the other games are
    zero), the mask "_final_obs", and "final_info" (the same entries, of the ended episodes).
    With `starts` (a `corner_env.starts.BatchedStartSampler`), every game that starts, by `reset`
    or once ended, starts where the sampler says, unless `reset`'s options give the starts; a
    sampler that names its `n_games` or its game (`config`) must name these games'. A sampler
    with `configs(games)` also gives those games their game (`BatchedGame.reset`'s configs) with
    their starts, and one whose `draw` gives None starts leaves them to the engine's draw in that
    game. `engine` builds the games' batch, `engine(n_games, config, seed=seed)`: the batched
    engine (`BatchedGame`) or a pymunk env per game (`corner_env.pymunk_games.PymunkGames`).
    """

    possible_agents = (PURSUER, EVADER)

    def __init__(
        self,
        n_games: int,
        config: GameConfig | None = None,
        *,
        seed: int | None = None,
        starts: BatchedStartSampler | None = None,
        engine: Callable[..., GameBatch] = BatchedGame,
    ) -> None:
        if starts is not None and not isinstance(starts, BatchedStartSampler):
            one_game = callable(getattr(starts, "draw_start", None))
            raise ValueError(
                f"starts must have draw(games, seed) or be None, got {starts!r}"
                + (" (one game's sampler, for the single-agent view)" if one_game else "")
            )
        self.games: GameBatch = engine(n_games, config, seed=seed)
        self.n_games = self.games.n_games
        drawn_for = getattr(starts, "n_games", None)
        if drawn_for is not None and drawn_for != self.n_games:
            raise ValueError(
                f"the start sampler draws for {drawn_for} games but n_games is {self.n_games}: "
                f"build it for n_games games"
            )
        drawn_game = getattr(starts, "config", None)
        if drawn_game is not None and drawn_game != self.games.config:
            raise ValueError(
                f"the start sampler draws starts of another game ({drawn_game}) than these games' "
                f"({self.games.config}): build it with their config"
            )
        self.starts = starts
        game = raw_env.from_config(self.games.config)
        self.single_observation_space = game.observation_space(PURSUER)
        self.single_action_space = game.action_space(PURSUER)

    @property
    def config(self) -> GameConfig:
        return self.games.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Start all games; `options` may give (N, 2) "pursuer" and "evader" starts."""
        options = options or {}
        pursuer, evader = options.get(PURSUER), options.get(EVADER)
        if self.starts is None or pursuer is not None or evader is not None:
            observations = self.games.reset(seed=seed, pursuer=pursuer, evader=evader)
            if self.starts is not None and seed is not None:
                self.starts.draw(np.empty(0, dtype=np.int64), seed)
        else:
            observations = self._restart(np.arange(self.n_games), seed)
        return observations, _step_infos(self.games)

    def _restart(self, index: np.ndarray, seed: int | None = None) -> np.ndarray:
        """Start the games `index` from the start sampler's draws (or the engine's own)."""
        if self.starts is None:
            return self.games.reset(index, seed=seed)
        pursuers, evaders = self.starts.draw(index, seed)
        drawn_configs = getattr(self.starts, "configs", None)
        configs = list(drawn_configs(index)) if callable(drawn_configs) else None
        try:
            return self.games.reset(
                index, seed=seed, pursuer=pursuers, evader=evaders, configs=configs
            )
        except ValueError:
            if pursuers is None or evaders is None:  # the engine's own draw found no start
                raise
        # The engine refused a start (nothing changed): its sight test, pymunk's with a tolerance,
        # can disagree with a sampler's (the planner's) on a grazing sight line. The refused games
        # draw again until one passes, as the single-agent view does.
        pursuers, evaders = np.array(pursuers, dtype=np.float64), np.array(evaders, np.float64)
        for k, game in enumerate(index.tolist()):
            for _ in range(START_REDRAWS):
                try:
                    self.games.reset(
                        [game],
                        seed=seed if k == 0 else None,
                        pursuer=pursuers[k : k + 1],
                        evader=evaders[k : k + 1],
                        configs=None if configs is None else configs[k : k + 1],
                    )
                    break
                except ValueError as error:
                    refused = error
                    again_p, again_e = self.starts.draw(np.array([game]))
                    pursuers[k] = np.reshape(np.asarray(again_p, dtype=np.float64), 2)
                    evaders[k] = np.reshape(np.asarray(again_e, dtype=np.float64), 2)
                    if configs is not None and callable(drawn_configs):
                        configs[k] = drawn_configs(np.array([game]))[0]
            else:
                raise ValueError(
                    f"starts: the engine refused {START_REDRAWS} starts in a row, the last: "
                    f"{refused}"
                ) from refused
        return self.games.observations()

    def step(
        self, actions: dict[str, ArrayLike]
    ) -> tuple[
        dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray, np.ndarray, dict[str, Any]
    ]:
        """One step of every game (see the class docstring)."""
        if not isinstance(actions, dict) or set(actions) != {PURSUER, EVADER}:
            raise ValueError(
                f"actions must be a dict with 'pursuer' and 'evader' arrays, got {actions!r}"
            )
        result = self.games.step(actions[PURSUER], actions[EVADER])
        infos: dict[str, Any] = _step_infos(self.games)
        ended = result.terminated | result.truncated
        observations = result.observations
        if ended.any():
            index = np.flatnonzero(ended)
            infos["final_obs"] = np.where(ended[:, None], observations, 0.0).astype(np.float32)
            infos["_final_obs"] = ended
            infos["final_info"] = _step_infos(self.games, index) | {"games": index}
            infos["_final_info"] = ended
            record = getattr(self.starts, "record", None)
            if callable(record):
                record(index, infos["final_info"])
            observations = self._restart(index)
            for key in ("los", "time", "outcome", "pursuer_position", "evader_position"):
                infos[key][index] = _step_infos(self.games, index)[key]
        rewards = {PURSUER: result.rewards, EVADER: 0.0 - result.rewards}
        return (
            {PURSUER: observations, EVADER: observations.copy()},
            rewards,
            result.terminated,
            result.truncated,
            infos,
        )


class RoleVectorEnv(gymnasium.vector.VectorEnv):
    """N games seen by one role (`role`, "pursuer" or "evader"), a batched `opponent` playing
    the other: a Gymnasium `VectorEnv` with same-step autoreset.

    Observations, actions and rewards are those of the single-agent `corner_env.SingleAgentEnv`
    for `role`, stacked; `infos` as `TwoRoleVectorEnv`'s, in Gymnasium's layout ("final_obs" an
    object array with None for games that did not end, "final_info" a dict of arrays with
    "_"-masks). The opponent acts on the same observation the learner sees, before the step.
    `starts` is a `corner_env.starts.BatchedStartSampler` and `engine` the games' batch, as for
    `TwoRoleVectorEnv`.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}  # noqa: RUF012 (Gymnasium's layout)

    def __init__(
        self,
        role: Role,
        opponent: BatchedPlayer,
        *,
        n_games: int,
        config: GameConfig | None = None,
        seed: int | None = None,
        starts: BatchedStartSampler | None = None,
        engine: Callable[..., GameBatch] = BatchedGame,
    ) -> None:
        self.role = check_role(role)
        self.opponent_role: Role = other_role(role)
        if not callable(getattr(opponent, "act", None)):
            raise ValueError(f"opponent must have act(observations), got {opponent!r}")
        played = getattr(opponent, "n_games", None)
        if played is not None and played != n_games:
            raise ValueError(
                f"the opponent plays {played} games but n_games is {n_games}: build it for "
                f"n_games games"
            )
        self.opponent = opponent
        self.game = TwoRoleVectorEnv(n_games, config, seed=seed, starts=starts, engine=engine)
        self.num_envs = self.game.n_games
        self.single_observation_space = self.game.single_observation_space
        self.single_action_space = self.game.single_action_space
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, self.num_envs
        )
        self._observations: np.ndarray | None = None

    @property
    def config(self) -> GameConfig:
        return self.game.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        observations, infos = self.game.reset(seed=seed, options=options)
        _reset_player(self.opponent, np.arange(self.num_envs), observations)
        self._observations = observations
        return observations, infos

    def step(
        self, actions: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._observations is None:
            raise ValueError("call reset() before step()")
        opponent_actions = self.opponent.act(self._observations)
        both, rewards, terminations, truncations, infos = self.game.step(
            {self.role: actions, self.opponent_role: opponent_actions}
        )
        observations = both[self.role]
        if "final_obs" in infos:
            ended = infos["_final_obs"]
            final = np.full(self.num_envs, None, dtype=object)
            for game in np.flatnonzero(ended):
                final[game] = infos["final_obs"][game]
            infos["final_obs"] = final
            infos["final_info"] = _masked_infos(infos["final_info"], ended)
            _reset_player(self.opponent, np.flatnonzero(ended), observations)
        self._observations = observations
        return observations, rewards[self.role], terminations, truncations, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to close: no render window, no subprocesses."""


def _masked_infos(final: dict[str, Any], ended: np.ndarray) -> dict[str, Any]:
    """The ended games' info entries as full-length arrays with Gymnasium's "_key" masks."""
    index = final.pop("games")
    out: dict[str, Any] = {}
    for key, values in final.items():
        full = np.zeros((len(ended), *values.shape[1:]), dtype=values.dtype)
        if values.dtype == object:
            full = np.full(len(ended), None, dtype=object)
        full[index] = values
        out[key] = full
        out[f"_{key}"] = ended.copy()
    return out


def role_vector_env(
    num_envs: int,
    role: Role,
    *,
    opponent: BatchedPlayer | None = None,
    config: GameConfig | None = None,
    seed: int | None = None,
    starts: BatchedStartSampler | Literal["env"] | None = None,
    **game_kwargs: Any,
) -> RoleVectorEnv:
    """The vector entry point of the Gymnasium ids: `num_envs` games of the batched engine seen
    by `role`, what `gymnasium.make_vec(id, num_envs)` builds.

    Left as None, the opponent is the single-agent view's own scripted player
    (`StarSeekingPursuer` against a learning evader, `CornerRushEvader` against a learning
    pursuer), one per game through `PerGamePlayers`, so that game g plays as
    `gymnasium.make(id)` would from the same start with the same actions. The game's parameters
    come as keyword arguments (those of `GameConfig`) or as `config`, not both, as for the view.
    `starts` is "env" (the env's start distribution, as None) or a batched start sampler
    (`corner_env.starts.BatchedStartSampler`) for `num_envs` games, such as
    `policies.BatchedWinnableStarts(config, num_envs, role=role)`.
    """
    if config is not None and game_kwargs:
        raise ValueError(
            f"give the game's parameters either as config or as keyword arguments, not both "
            f"(got config and {sorted(game_kwargs)})"
        )
    if config is None:
        config = GameConfig(**game_kwargs)
    learner = check_role(role)
    if isinstance(starts, str):
        if starts != "env":
            raise ValueError(
                f"starts must be 'env', None or a batched start sampler with draw(games, seed), "
                f"got {starts!r}"
            )
        starts = None
    if opponent is None:
        scripted = StarSeekingPursuer if other_role(learner) == PURSUER else CornerRushEvader
        opponent = PerGamePlayers(scripted, num_envs, config)
    return RoleVectorEnv(role, opponent, n_games=num_envs, config=config, seed=seed, starts=starts)
