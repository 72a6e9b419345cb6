"""Property-based tests of the env (hypothesis) over configurations, starts and action sequences.

After every step, tools/fuzz_env.py's `StepChecker` checks against closed forms written
there (not taken from corner_env): finite observations, rewards and infos; both agents in the
arena and out of the obstacle; no move longer than top speed * dt (plus the documented slack);
line of sight as the sight line's depth into the obstacle says; zero-sum rewards of the right
size; outcomes consistent with terminations, truncations and `agents`; observations inside the
Box. The longer run is `python tools/fuzz_env.py --seconds N`. derandomize=True: CI draws the
same examples every time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from corner_env import CONTACT_GAP, GameConfig, parallel_env
from corner_env.config import (
    ARENA_HALF_WIDTH_RANGE,
    DT_RANGE,
    MAX_CYCLES_LIMIT,
    MIN_CORNER_ANGLE,
    SPEED_RANGE,
)
from tools.fuzz_env import StepChecker, clearance, surface_points

PROPERTY_SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)


def _log_range(low: float, high: float) -> st.SearchStrategy[float]:
    """Values of [low, high] spread over its decades, its ends included."""
    exponents = st.floats(math.log10(low), math.log10(high))
    return st.one_of(st.sampled_from([low, high]), exponents.map(lambda e: 10.0**e)).map(
        lambda v: min(high, max(low, v))
    )


@st.composite
def configurations(draw: st.DrawFn) -> dict:
    """Constructor arguments from anywhere in the space GameConfig accepts."""
    half = draw(_log_range(*ARENA_HALF_WIDTH_RANGE))
    dt = draw(_log_range(*DT_RANGE))
    # A move per step from a ten-thousandth of the arena to ten thousand arenas, often enough.
    move = draw(st.one_of(st.none(), _log_range(1e-4, 1e4).map(lambda r: r * half)))
    speeds = []
    for _ in range(2):
        speed = draw(_log_range(*SPEED_RANGE)) if move is None else move / dt
        speeds.append(min(SPEED_RANGE[1], max(SPEED_RANGE[0], speed)))
    distances = []
    for _ in range(2):
        high = max(2 * CONTACT_GAP, half * draw(st.floats(0.01, 1.0)))
        distances.append((high * draw(st.floats(1e-6, 1.0)), high))
    return {
        "corner_angle": draw(st.floats(MIN_CORNER_ANGLE, math.pi - MIN_CORNER_ANGLE)),
        "pursuer_speed": speeds[0],
        "evader_speed": speeds[1],
        "dt": dt,
        "max_cycles": draw(st.integers(1, 40)),
        "arena_half_width": half,
        "terminate_in_star": draw(st.booleans()),
        "pursuer_distance": distances[0],
        "evader_distance": distances[1],
    }


# An action: uniform in the box, scaled up to 1e300, or aimed at a place where surfaces meet.
commands = st.tuples(
    st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.sampled_from([0.0, 0.0, 1.0, 10.0, 300.0])
).map(lambda c: [c[0] * 10.0 ** c[2], c[1] * 10.0 ** c[2]])
aims = st.integers(0, 11)


def _near_surface(alpha: float, half: float, place: int, exponent: float, turn: float):
    x, y = surface_points(alpha, half)[place % len(surface_points(alpha, half))]
    reach = half * 10.0**exponent
    return (x + reach * math.cos(turn), y + reach * math.sin(turn))


@settings(PROPERTY_SETTINGS, max_examples=500)
@given(
    kwargs=configurations(),
    seed=st.integers(0, 2**31 - 1),
    given_starts=st.lists(
        st.tuples(st.integers(0, 11), st.floats(-9.0, 0.0), st.floats(0.0, 2 * math.pi)),
        max_size=2,
    ),
    plan=st.lists(st.tuples(st.one_of(commands, aims), st.one_of(commands, aims)), max_size=40),
)
def test_every_step_keeps_the_invariants(kwargs, seed, given_starts, plan):
    game = parallel_env(**kwargs)
    alpha, half = game.config.corner_angle, game.config.arena_half_width
    options = {
        agent: _near_surface(alpha, half, *start)
        for agent, start in zip(("pursuer", "evader"), given_starts, strict=False)
    }
    try:
        observations, infos = game.reset(seed=seed, options=options)
    except ValueError as error:  # a refused start must be one the rule refuses
        for x, y in options.values():
            wall = half - max(abs(x), abs(y))
            if min(wall, clearance(x, y, alpha)) < CONTACT_GAP * (1 + 1e-6):
                return
        assert "do not see each other" in str(error) or "no random start" in str(error)
        return
    checker = StepChecker(game)
    checker.start(observations, infos)
    places = surface_points(alpha, half)
    for pair in plan:
        if not game.agents:
            break
        actions = {}
        for agent, command in zip(("pursuer", "evader"), pair, strict=True):
            if isinstance(command, int):  # full speed at a place where surfaces meet
                x, y = checker.positions[agent]
                tx, ty = places[command % len(places)]
                command = [tx - x, ty - y]
            actions[agent] = command
        checker.step(actions, game.step(actions))
    assert checker.failures == []


junk = st.one_of(
    st.none(),
    st.text(max_size=3),
    st.booleans(),
    st.lists(st.booleans(), min_size=2, max_size=2),
    st.lists(st.text(max_size=2), min_size=2, max_size=2),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=4).filter(
        lambda v: len(v) != 2 or not all(math.isfinite(x) for x in v)
    ),
    st.dictionaries(st.text(max_size=2), st.floats(), max_size=2),
    st.integers(),
    st.builds(
        lambda v: np.ma.masked_array(v, mask=[True, False]),
        st.lists(st.floats(-1, 1), min_size=2, max_size=2),
    ),
)


@PROPERTY_SETTINGS
@given(bad=junk, who=st.sampled_from(["pursuer", "evader"]))
def test_anything_but_two_finite_real_numbers_is_refused_and_changes_nothing(bad, who):
    game = parallel_env()
    game.reset(seed=1)
    game.step({"pursuer": [0.3, 0.2], "evader": [-0.2, 0.1]})
    before = (game.state().tobytes(), game.np_random.bit_generator.state)
    other = "evader" if who == "pursuer" else "pursuer"
    with pytest.raises(ValueError, match=f"action for '{who}'"):
        game.step({who: bad, other: [0.0, 0.0]})
    assert (game.state().tobytes(), game.np_random.bit_generator.state) == before
    with pytest.raises(ValueError, match=f"options\\['{who}'\\]"):
        game.reset(seed=2, options={who: bad} if bad is not None else {who: "none"})
    assert (game.state().tobytes(), game.np_random.bit_generator.state) == before


_FIELDS = {
    "corner_angle": (MIN_CORNER_ANGLE, math.pi - MIN_CORNER_ANGLE),
    "arena_half_width": ARENA_HALF_WIDTH_RANGE,
    "pursuer_speed": SPEED_RANGE,
    "evader_speed": SPEED_RANGE,
    "dt": DT_RANGE,
    "max_cycles": (1, MAX_CYCLES_LIMIT),
}


@PROPERTY_SETTINGS
@given(name=st.sampled_from(sorted(_FIELDS)), where=st.floats(0.0, 1.0), beyond=st.integers(0, 3))
def test_config_accepts_its_ranges_and_refuses_beyond_them_by_name(name, where, beyond):
    """Inside its range (beyond == 0) a value is taken as given; below it, above it or infinite
    it raises ValueError naming the field."""
    low, high = _FIELDS[name]
    if name == "max_cycles":
        value = [low + round(where * (high - low)), 0, high + 1, 10**400][beyond]
    else:
        value = [low + where * (high - low), low / 2, high * 2, math.inf][beyond]
    kwargs = {name: value}
    if name == "arena_half_width" and beyond == 0:  # random starts must fit in the arena
        kwargs |= {"pursuer_distance": (value / 2, value), "evader_distance": (value / 2, value)}
    if beyond:
        with pytest.raises(ValueError, match=name):
            GameConfig(**kwargs)
    else:
        assert getattr(GameConfig(**kwargs), name) == value
