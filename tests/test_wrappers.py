"""The training wrappers, each against an independent reference: a mirrored game for the canonical
frame, the planner's value for the shaping layer, the plain env for heading actions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corner_env import GameConfig, SingleAgentEnv
from corner_env.geometry import polar_angle, reflect_across_bisector
from corner_env.vector import PerGamePlayers
from corner_env.vector_sb3 import RoleVecEnv
from policies import plan_pursuit
from training.layers.vec_envs import VecValueShaping
from training.layers.wrappers import CanonicalFrame, HeadingActions
from training.players.registry import make_player

ALPHA = 1.2  # a corner whose bisector (0.6 rad) is no axis of the arena's box
CONFIG = GameConfig(corner_angle=ALPHA)
# A pursuer in the upper component (polar angle above ALPHA) and an evader in sight of it.
UPPER = ((-3.0, 2.5), (2.0, 3.0))


def mirror(point: tuple[float, float]) -> tuple[float, float]:
    x, y = reflect_across_bisector(point, ALPHA)
    return float(x), float(y)


def pursuer_env(config: GameConfig = CONFIG) -> SingleAgentEnv:
    """The pursuer learns, against the corner-rush evader: it plays mirror images as mirror
    images (it picks its hidden edge by the side of the bisector the pursuer is on)."""
    return SingleAgentEnv("pursuer", make_player("corner_rush", "evader", config), config=config)


def test_the_two_starts_are_mirror_images_in_different_components() -> None:
    (p, e), p_low = UPPER, mirror(UPPER[0])
    assert float(polar_angle(*p, ALPHA)) > ALPHA  # upper component: the wrapper reflects it
    assert ALPHA - math.pi < float(polar_angle(*p_low, ALPHA)) < 0.0  # lower: left as it is
    assert mirror(mirror(e)) == pytest.approx(e)


def test_canonical_frame_plays_a_start_and_its_mirror_as_one_game() -> None:
    upper, lower = CanonicalFrame(pursuer_env()), CanonicalFrame(pursuer_env())
    p, e = UPPER
    obs_u, info_u = upper.reset(options={"pursuer": p, "evader": e})
    obs_l, info_l = lower.reset(options={"pursuer": mirror(p), "evader": mirror(e)})
    np.testing.assert_allclose(obs_u, obs_l, atol=1e-6)  # the learner sees one game
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1.0, 1.0, 2).astype(np.float32)
        obs_u, r_u, term_u, trunc_u, info_u = upper.step(action)
        obs_l, r_l, term_l, trunc_l, info_l = lower.step(action)
        # The same action in the canonical frame moves the real pursuers as mirror images.
        for who in ("pursuer_position", "evader_position"):
            np.testing.assert_allclose(mirror(info_u[who]), info_l[who], atol=1e-6)
        np.testing.assert_allclose(obs_u, obs_l, atol=1e-6)
        assert (r_u, term_u, trunc_u) == (r_l, term_l, trunc_l)
        if term_u or trunc_u:
            break
    assert not (term_u or trunc_u), "the episode should outlast the 30 steps compared"


def test_canonical_frame_observation_space_holds_the_mirrored_positions() -> None:
    env = CanonicalFrame(pursuer_env())
    obs, _ = env.reset(options={"pursuer": UPPER[0], "evader": UPPER[1]})
    assert env.observation_space.contains(obs)
    assert env.observation_space.high[0] == pytest.approx(math.sqrt(2.0))


def test_heading_actions_move_at_top_speed_in_the_commanded_direction() -> None:
    env = HeadingActions(pursuer_env(GameConfig()))
    _, info = env.reset(options={"pursuer": (3.0, -4.0), "evader": (-2.0, 3.0)})
    before = np.array(info["pursuer_position"])
    _, _, _, _, info = env.step(np.array([0.03, 0.04], np.float32))
    moved = np.array(info["pursuer_position"]) - before
    np.testing.assert_allclose(moved, 0.05 * np.array([0.6, 0.8]), atol=1e-9)  # v_p dt = 0.05
    np.testing.assert_array_equal(env.action(np.zeros(2)), np.zeros(2))


def value(info: dict, config: GameConfig) -> float:
    """The shaping potential as documented: the planner's t_f* from the current positions,
    capped by the time left, and 0 once sight is lost."""
    if not info["los"]:
        return 0.0
    tf = plan_pursuit(
        info["pursuer_position"],
        info["evader_position"],
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    ).tracking_time
    return min(tf, config.horizon - info["time"])


# Two starts of the docs' examples: the evader wins (t_f* = 2.243 s), the pursuer reaches S* (inf).
EVADER_WINS = {"pursuer": (1.66, -2.85), "evader": (-1.0, math.sqrt(3.0))}
PURSUER_WINS = {"pursuer": (4.0, -1.0), "evader": (-1.0, math.sqrt(3.0))}


class FixedStart:
    """A start sampler that starts every game from `start`."""

    def __init__(self, start: dict) -> None:
        self.start = start

    def draw(self, games: np.ndarray, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        rows = (len(games), 1)
        return np.tile(self.start["pursuer"], rows), np.tile(self.start["evader"], rows)


def shaped_episode(
    role: str, gamma: float, start: dict = EVADER_WINS
) -> tuple[list[float], list[float], str]:
    """An episode in the shaping layer over one game, from `start`: each step's shaping term
    as added, the potential before each step (the last is the end's), the outcome."""
    config = GameConfig()
    if role == "pursuer":
        opponent, learner = "plan_aware", make_player("analytic", "pursuer", config)
    else:
        opponent, learner = "analytic", make_player("plan_aware", "evader", config)
    other = "evader" if role == "pursuer" else "pursuer"
    players = PerGamePlayers(lambda: make_player(opponent, other, config), 1)
    engine = RoleVecEnv(role, players, n_games=1, config=config, starts=FixedStart(start))
    env = VecValueShaping(engine, role, gamma)
    games = engine.games

    def now() -> dict:
        return {
            "los": bool(games.los[0]),
            "time": int(games.steps[0]) * config.dt,
            "pursuer_position": tuple(games.pursuer[0].tolist()),
            "evader_position": tuple(games.evader[0].tolist()),
        }

    observations = env.reset()
    learner.reset()
    terms, potentials = [], [value(now(), config)]
    while True:
        action = np.asarray(learner.act(observations[0]), np.float32)
        observations, _, dones, infos = env.step(action[None])
        terms.append(float(env.shaping[0]))
        if dones[0]:
            assert not infos[0]["TimeLimit.truncated"]
            potentials.append(0.0)
            return terms, potentials, infos[0]["outcome"]
        potentials.append(value(now(), config))


@pytest.mark.parametrize(
    ("role", "sign", "start", "outcome", "start_value"),
    [
        ("pursuer", 1.0, EVADER_WINS, "escaped", 2.243),
        ("evader", -1.0, EVADER_WINS, "escaped", 2.243),
        ("pursuer", 1.0, PURSUER_WINS, "pursuer_in_star", GameConfig().horizon),
    ],
)
def test_value_shaping_adds_gamma_v_next_minus_v_with_the_role_sign(
    role, sign, start, outcome, start_value
) -> None:
    gamma = 0.9
    terms, v, ended = shaped_episode(role, gamma, start)
    assert ended == outcome and len(terms) > 5
    for k, term in enumerate(terms):
        assert term == pytest.approx(sign * (gamma * v[k + 1] - v[k]), abs=1e-9), k
    # Potential-based: the discounted shaping telescopes to gamma^T V(end) - V(start), with
    # V(end) = 0 at a termination, whatever happened in between.
    total = sum(gamma**k * term for k, term in enumerate(terms))
    assert total == pytest.approx(-sign * v[0], abs=1e-9)
    assert v[0] == pytest.approx(start_value, abs=1e-3)


def test_value_shaping_rewards_the_evader_for_cutting_the_guarantee() -> None:
    # With gamma = 1 each step's shaping is V(s) - V(s') for the evader: positive exactly when its
    # move cut the pursuer's guarantee by more than the step's own dt.
    terms, v, _ = shaped_episode("evader", 1.0)
    gains = np.array(terms)
    np.testing.assert_allclose(gains, np.array(v[:-1]) - np.array(v[1:]), atol=1e-9)
    assert gains[-1] > 0.0  # the escape drops the potential to 0
