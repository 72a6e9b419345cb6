"""The dominant pursuer and the scripted evaders, played in the real environment."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from corner_env import (
    CONTACT_GAP,
    CornerRushEvader,
    GameConfig,
    decode_observation,
    parallel_env,
)
from corner_env.geometry import distance_to_obstacle, in_obstacle, reflect_across_bisector
from policies import (
    DominantPursuer,
    PlanAwareEvader,
    RandomEvader,
    ShadowSeekingEvader,
    StraightEvader,
    plan_pursuit,
)
from policies.players import out_of_obstacle

Point = tuple[float, float]
# Seconds by which an escape in the env may precede t_f*: none but the float32 observation's
# rounding of the positions the pursuer follows (a claim 1 % too high fails by far more).
CLAIM_TOLERANCE = 1e-4
CONFIG = GameConfig()
# Games beyond the default: a sharp and a blunt corner, an evader faster than the pursuer.
GAMES = [CONFIG, GameConfig(corner_angle=0.8), GameConfig(corner_angle=2.4, evader_speed=1.3)]


def plan_for(p, e, config=CONFIG):
    return plan_pursuit(
        p,
        e,
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )


def starts(
    n: int, seed: int, terminal: str, config=CONFIG, margin_steps: int = 0
) -> list[tuple[Point, Point]]:
    """Random visible starts whose plan ends as `terminal`, pursuer in either component.

    With `margin_steps`, only starts the evader still wins from that many steps of its travel
    farther out on its ray: the others are ties that the env's discrete time may decide for the
    pursuer (it reaches S* within a step of the evader's escape).
    """
    rng = np.random.default_rng(seed)
    lo = config.corner_angle - math.pi
    out = []
    while len(out) < n:
        fe, fp = rng.uniform(lo, math.pi, 2)
        re, r = rng.uniform(1, 5), rng.uniform(2, 8)
        e = (re * math.cos(fe), re * math.sin(fe))
        p = (r * math.cos(fp), r * math.sin(fp))
        try:
            plan = plan_for(p, e, config)
            parallel_env(corner_angle=config.corner_angle).reset(
                options={"pursuer": p, "evader": e}
            )
        except ValueError:  # a start in the obstacle, or an invisible pair
            continue
        if margin_steps:
            back = 1.0 + margin_steps * config.evader_speed * config.dt / re
            if math.isinf(plan_for(p, (e[0] * back, e[1] * back), config).tracking_time):
                continue
        if plan.terminal == terminal and (terminal == "star" or plan.tracking_time > 0.3):
            out.append((p, e))
    return out


def play(pursuer, evader, p0, e0, config=CONFIG):
    env = parallel_env(
        **{k: getattr(config, k) for k in ("evader_speed", "corner_angle", "pursuer_speed")}
    )
    obs, _ = env.reset(seed=0, options={"pursuer": p0, "evader": e0})
    pursuer.reset()
    getattr(evader, "reset", lambda: None)()  # corner_env's CornerRushEvader keeps no memory
    info = {}
    while env.agents:
        obs, _, _, _, info = env.step(
            {"pursuer": pursuer.act(obs["pursuer"]), "evader": evader.act(obs["evader"])}
        )
    return info["pursuer"]["outcome"], info["pursuer"]["time"]


def evader_suite(seed: int, config=CONFIG):
    yield PlanAwareEvader(config)
    yield ShadowSeekingEvader(config)
    yield RandomEvader(config, seed=seed)
    for k in range(8):
        yield StraightEvader(config, direction=k * math.pi / 4)


@pytest.mark.parametrize("game", range(len(GAMES)))
@pytest.mark.parametrize("terminal", ["bar", "star"])
def test_open_loop_pursuer_keeps_sight_until_tf(terminal, game):
    config = GAMES[game]
    for i, (p0, e0) in enumerate(starts(4, 10 + game + len(terminal), terminal, config)):
        plan = plan_for(p0, e0, config)
        for evader in evader_suite(i, config):
            outcome, t = play(DominantPursuer(config), evader, p0, e0, config)
            if outcome == "escaped":
                # Sight is read at step ends, where the pursuer is on its plan: no evader may
                # break it before t_f* (up to the float32 observation's rounding).
                assert t >= plan.tracking_time - CLAIM_TOLERANCE, (p0, e0, type(evader).__name__, t)
            else:
                assert outcome in ("pursuer_in_star", "timeout")


@pytest.mark.parametrize("game", range(len(GAMES)))
@pytest.mark.parametrize("terminal", ["bar", "corner"])
def test_plan_aware_evader_breaks_sight_right_after_tf(terminal, game):
    """The value is tight in the env: the agents are points, so the evader's best attack (at the
    final bar's touching point, or round the corner) is open to it, anywhere."""
    config = GAMES[game]
    for p0, e0 in starts(6, 3 + game + len(terminal), terminal, config, margin_steps=2):
        plan = plan_for(p0, e0, config)
        outcome, t = play(DominantPursuer(config), PlanAwareEvader(config), p0, e0, config)
        assert outcome == "escaped"
        assert plan.tracking_time - CLAIM_TOLERANCE <= t <= plan.tracking_time + 3 * config.dt


def spiral_starts(n: int, seed: int, config=CONFIG) -> list[tuple[Point, Point]]:
    """Random starts the evader wins whose plan rides the bar (C-ST, ST-C-ST): the pursuer just
    ahead of the evader's first bar, inside its usable part (r < v_p R_e / v_e), either side."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        fe, re = rng.uniform(0.3, math.pi - 0.3), rng.uniform(1.5, 4.0)
        fp = fe - math.pi + rng.uniform(1e-3, 0.15)
        if not config.corner_angle - math.pi < fp < 0.0:
            continue
        r = re * config.pursuer_speed / config.evader_speed * rng.uniform(0.3, 1.0)
        p = (r * math.cos(fp), r * math.sin(fp))
        e = (re * math.cos(fe), re * math.sin(fe))
        if rng.random() < 0.5:  # the pursuer above the corner: the mirror image
            p, e = (
                tuple(reflect_across_bisector(p, config.corner_angle)),
                tuple(reflect_across_bisector(e, config.corner_angle)),
            )
        plan = plan_for(p, e, config)
        back = 1.0 + 2 * config.evader_speed * config.dt / re  # two steps' margin, as above
        if (
            "C" in plan.word
            and plan.terminal in ("bar", "corner")
            and plan.tracking_time > 0.3
            and not math.isinf(plan_for(p, (e[0] * back, e[1] * back), config).tracking_time)
        ):
            out.append((p, e))
    return out


# Games 0 and 1: with the evader faster than the pursuer (game 2) the rides near the bar found
# here all reach S* (about 1 start in 400 rides at all).
@pytest.mark.parametrize("game", [0, 1])
def test_sight_breaks_right_after_tf_on_spiral_words(game):
    """On the words that ride the bar too, the claimed value is tight from both sides in the
    env: the open-loop pursuer keeps sight until t_f*, the plan-aware evader breaks it within
    a few steps after."""
    config = GAMES[game]
    for p0, e0 in spiral_starts(4, 40 + game, config):
        plan = plan_for(p0, e0, config)
        outcome, t = play(DominantPursuer(config), PlanAwareEvader(config), p0, e0, config)
        assert outcome == "escaped", (p0, e0, plan.word)
        assert plan.tracking_time - CLAIM_TOLERANCE <= t <= plan.tracking_time + 3 * config.dt


def test_feedback_guarantee_never_shrinks():
    for p0, e0 in starts(2, 5, "bar"):
        env = parallel_env()
        obs, _ = env.reset(seed=0, options={"pursuer": p0, "evader": e0})
        pursuer = DominantPursuer(CONFIG, feedback=True)
        evader = ShadowSeekingEvader(CONFIG)
        guarantees = []
        while env.agents:
            action = pursuer(obs["pursuer"])
            now = decode_observation(obs["pursuer"], CONFIG).time
            guarantees.append(now + pursuer.plan.tracking_time)
            obs, _, _, _, _ = env.step({"pursuer": action, "evader": evader(obs["evader"])})
        g = np.minimum(np.array(guarantees), 1e9)  # a win (inf) is the largest guarantee
        initial = plan_pursuit(p0, e0).tracking_time
        assert g[0] == pytest.approx(initial, rel=1e-6)
        # Non-decreasing up to the discretisation of one step's motion.
        assert np.all(np.diff(g) >= -2 * CONFIG.dt * CONFIG.evader_speed)
        assert g[-1] >= initial - CONFIG.dt


@pytest.mark.parametrize("corner_angle", [0.5, 0.8604947252174222, 2.0, 2.9])
def test_out_of_obstacle_moves_decoded_points_just_outside_the_nearest_edge(corner_angle):
    # Points a float32 observation's resolution inside each edge, at distances up to the arena's.
    rng = np.random.default_rng(1)
    for edge, normal in (
        (math.pi, math.pi / 2),
        (math.pi + corner_angle, corner_angle - math.pi / 2),
    ):
        for r in rng.uniform(0.1, 9.0, size=20):
            depth = rng.uniform(0.0, 1e-6)
            inside = r * np.array([math.cos(edge), math.sin(edge)]) - depth * np.array(
                [math.cos(normal), math.sin(normal)]
            )
            assert in_obstacle(*inside, corner_angle)
            moved = out_of_obstacle(inside, corner_angle)
            assert not in_obstacle(*moved, corner_angle)
            assert distance_to_obstacle(*moved, corner_angle) == pytest.approx(
                CONTACT_GAP, rel=1e-3
            )
            assert np.hypot(*(moved - inside)) <= depth + 2 * CONTACT_GAP
    free = np.array([1.0, 0.5])
    assert np.array_equal(out_of_obstacle(free, corner_angle), free)


def test_feedback_pursuer_plays_an_evader_sliding_along_an_oblique_edge():
    # Regression: the evader pressed against E2 (CONTACT_GAP off it) decodes from the float32
    # observation just inside the obstacle, and the feedback pursuer's planner refused it.
    env = parallel_env(corner_angle=0.8604947252174222, max_cycles=120)
    pursuer = DominantPursuer(env.config, feedback=True)
    observations, _ = env.reset(
        seed=0,
        options={
            "pursuer": (-3.106955044783545, -4.007153941002804),
            "evader": (-0.9838021388110024, -2.300906934502869),
        },
    )
    edge = math.pi + env.config.corner_angle
    into_edge = [math.cos(edge - math.pi / 2), math.sin(edge - math.pi / 2)]  # against E2
    pressed = False
    while env.agents:
        actions = {"pursuer": pursuer(observations["pursuer"]), "evader": into_edge}
        observations, _, _, _, _ = env.step(actions)
        seen = decode_observation(observations["pursuer"], env.config)
        pressed |= bool(in_obstacle(*seen.evader, env.config.corner_angle))
    assert pressed  # the decoded evader did fall inside: the case the fix is for


# --- players never reset between episodes -----------------------------------------------------

# Two winnable starts, t_f* about 4.0 s (ends at the bar) and 1.8 s (at the corner), the pursuer
# in either component.
FIRST = ((-4.69, 3.39), (2.63, -1.07))
SECOND = ((-5.29, 2.56), (-1.0, 0.34))


def test_players_never_reset_play_each_episode_from_its_own_start() -> None:
    """A player never reset between episodes reads the new start from the observation: the
    pursuer replans for the second start, and the evader acts as a fresh one would."""
    env = parallel_env()
    pursuer, evader = DominantPursuer(CONFIG), PlanAwareEvader(CONFIG)
    observations, _ = env.reset(options={"pursuer": FIRST[0], "evader": FIRST[1]})
    pursuer.act(observations["pursuer"])
    evader.act(observations["evader"])
    observations, _ = env.reset(options={"pursuer": SECOND[0], "evader": SECOND[1]})
    action = evader.act(observations["evader"])  # no reset() in between
    pursuer.act(observations["pursuer"])
    first, second = plan_pursuit(*FIRST), plan_pursuit(*SECOND)
    assert (first.terminal, second.terminal) == ("bar", "corner")  # two attacks: two headings
    first, second = first.tracking_time, second.tracking_time
    assert abs(first - second) > 0.1  # the two starts are told apart by their values
    assert pursuer.plan.tracking_time == pytest.approx(second, rel=1e-6)
    np.testing.assert_array_equal(action, PlanAwareEvader(CONFIG).act(observations["evader"]))


# --- the corner rush round the corner -----------------------------------------------------------

# A start the corner-rushing evaders win at the corner (ST/corner, t_f* about 2.1 s): the evader
# runs in beside edge E2, and its last full-speed step towards the point off the corner above E1
# ends within EDGE_OFFSET of the corner, beside E2 still.
SHORT_OF_THE_CORNER = (
    (4.091435620167602, -3.200884369852606),
    (0.058453353596715704, -1.2587072482859223),
)


def corner_players(config: GameConfig):
    yield DominantPursuer(config), PlanAwareEvader(config)
    yield DominantPursuer(config), CornerRushEvader(config)
    yield DominantPursuer(config, feedback=True), PlanAwareEvader(config)
    yield DominantPursuer(config, feedback=True), CornerRushEvader(config)


def test_corner_rushing_evaders_round_the_corner_from_a_run_that_ends_just_short_of_it():
    p0, e0 = SHORT_OF_THE_CORNER
    plan = plan_for(p0, e0)
    assert plan.terminal == "corner" and plan.tracking_time < CONFIG.horizon - 1.0
    for pursuer, evader in corner_players(CONFIG):
        outcome, t = play(pursuer, evader, p0, e0)
        assert outcome == "escaped", (type(evader).__name__, pursuer.feedback)
        assert plan.tracking_time - CLAIM_TOLERANCE <= t <= plan.tracking_time + 2 * CONFIG.dt


@pytest.mark.parametrize("corner_angle", [math.pi / 2, 1.0, 2.5])
def test_corner_rushing_evaders_leave_the_corner_from_beside_the_edge_the_pursuer_sees(
    corner_angle,
):
    """An evader at the corner, beside the edge in the pursuer's view and behind the corner as
    seen along the hidden edge, is not on the hidden edge: it steps round the corner first
    instead of running along the hidden edge's direction into the other edge."""
    config = GameConfig(corner_angle=corner_angle)
    angle = (corner_angle - math.pi) / 2.0  # midway between E2 and the x-axis, outside S*
    u = (math.cos(angle), math.sin(angle))
    p0, e0 = (4.0 * u[0], 4.0 * u[1]), (5e-5 * u[0], 5e-5 * u[1])
    plan = plan_for(p0, e0, config)
    assert plan.terminal == "corner"
    for pursuer, evader in corner_players(config):
        outcome, t = play(pursuer, evader, p0, e0, config)
        assert outcome == "escaped", (type(evader).__name__, pursuer.feedback)
        assert t <= plan.tracking_time + 2 * config.dt
