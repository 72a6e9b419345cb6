"""Fuzz the corner tracking env over every configuration `GameConfig` accepts; count failures.

    python tools/fuzz_env.py --seconds 600 [--total-timesteps N] [--seed 0]

Each episode draws a configuration from the whole accepted space (every parameter somewhere in
its allowed range, log-uniform where the range spans decades, often at its ends), a start (a
seeded random one, or one given a few CONTACT_GAP to a few units from a surface: the corner, an
edge, a wall, an arena corner, the pockets where an edge meets a wall) and, for each agent, a way
of acting (uniform in the box, commands up to 1e300 long, full speed at a corner or a pocket,
along or into an edge, still). After every step `StepChecker` checks, against closed forms
written here and not taken from corner_env: finite observations, rewards and infos; observations
in their Box; both agents inside the arena and outside the obstacle; no move longer than
top speed * dt (plus the MAX_SLIDES * CONTACT_GAP the nudges off surfaces may add); line of sight
as the segment's depth into the obstacle says (ties within rounding of LOS_TOLERANCE left out);
zero-sum rewards of the right size; outcomes, terminations, truncations and `agents` consistent.
Given starts that reset refuses must be within CONTACT_GAP of a surface or out of sight; every
50th episode is replayed from its seed and must repeat bit for bit.

It prints steps tried, episodes, refused starts and failures (the first `--show` with what
reproduces them), and exits with status 1 if any failed. tests/test_env_properties.py runs the
same checker under hypothesis in CI.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from corner_env import CONTACT_GAP, LOS_TOLERANCE, parallel_env
from corner_env.config import (
    ARENA_HALF_WIDTH_RANGE,
    DT_RANGE,
    MIN_CORNER_ANGLE,
    SPEED_RANGE,
)
from corner_env.world import MAX_SLIDES

ROUNDING = 1e-12  # relative: float64 arithmetic on the arena's coordinates, with room to spare
REPLAY_EVERY = 50  # episodes between bit-for-bit replays
MAX_EPISODE_STEPS = 1000  # an episode with a horizon longer than this is left unfinished


# --- closed forms of the game's geometry --------------------------------------------------------


def edge_depths(x: float, y: float, corner_angle: float) -> tuple[float, float]:
    """How far (x, y) lies past the lines of E1 and E2, positive on the obstacle's side.

    E1 runs from the corner along (-1, 0), E2 along (cos(pi + a), sin(pi + a)); the obstacle, a
    wedge narrower than pi, is where both are >= 0 (cross products with the edges' directions).
    """
    return -y, y * math.cos(corner_angle) - x * math.sin(corner_angle)


def clearance(x: float, y: float, corner_angle: float) -> float:
    """Distance from (x, y) to the obstacle wedge; minus the depth inside it."""
    past_e1, past_e2 = edge_depths(x, y, corner_angle)
    if past_e1 >= 0.0 and past_e2 >= 0.0:
        return -min(past_e1, past_e2)
    nearest = math.inf
    for ux, uy in ((-1.0, 0.0), (-math.cos(corner_angle), -math.sin(corner_angle))):
        along = max(0.0, x * ux + y * uy)
        nearest = min(nearest, math.hypot(x - along * ux, y - along * uy))
    return nearest


def sight_depth(p: tuple[float, float], e: tuple[float, float], corner_angle: float) -> float:
    """How deep the segment p-e cuts into the obstacle: max over the segment of the smaller of the
    two edge depths (both linear along it, so the max is at an end or where they are equal)."""
    f0, g0 = edge_depths(*p, corner_angle)
    f1, g1 = edge_depths(*e, corner_angle)
    best = max(min(f0, g0), min(f1, g1))
    slope = (f1 - f0) - (g1 - g0)
    if slope != 0.0:
        s = min(1.0, max(0.0, (g0 - f0) / slope))
        best = max(best, min(f0 + s * (f1 - f0), g0 + s * (g1 - g0)))
    return best


def in_star(x: float, y: float, corner_angle: float) -> bool:
    """S*, the closed wedge of polar angles [0, corner_angle]: the obstacle turned half a turn."""
    past_e1, past_e2 = edge_depths(-x, -y, corner_angle)
    return past_e1 >= 0.0 and past_e2 >= 0.0


# --- the checker ----------------------------------------------------------------------------------


class StepChecker:
    """Checks one episode of a parallel env, step by step; `failures` collects what broke."""

    def __init__(self, game: Any) -> None:
        self.game = game
        self.config = game.config
        self.failures: list[str] = []
        self.steps = 0
        space = game.observation_space("pursuer")
        self.low, self.high = space.low.tolist(), space.high.tolist()

    def fail(self, message: str) -> None:
        self.failures.append(f"step {self.steps}: {message}")

    def start(self, observations: dict, infos: dict) -> None:
        self.steps = 0
        self.positions = self._positions(infos)
        self._check_observations(observations, infos)
        if not infos["pursuer"]["los"]:
            self.fail("the start is out of sight")
        self._check_places()

    def step(self, actions: dict, result: tuple) -> None:
        """Check the outcome `result` of `game.step(actions)` from the positions before it."""
        observations, rewards, terminations, truncations, infos = result
        config = self.config
        self.steps += 1
        before, after = self.positions, self._positions(infos)
        self.positions = after
        self._check_observations(observations, infos)
        self._check_places()
        for agent, speed in (("pursuer", config.pursuer_speed), ("evader", config.evader_speed)):
            reach = speed * config.dt
            moved = math.dist(before[agent], after[agent])
            if moved > reach * (1.0 + ROUNDING) + 3 * MAX_SLIDES * CONTACT_GAP:
                self.fail(f"{agent} moved {moved!r} in a step, more than {reach!r}")

        p, e = after["pursuer"], after["evader"]
        depth = sight_depth(p, e, config.corner_angle)
        los = infos["pursuer"]["los"]
        scale = max(1.0, *map(abs, (*p, *e)))
        if abs(depth - LOS_TOLERANCE) > 1e3 * ROUNDING * scale and los != (depth < LOS_TOLERANCE):
            self.fail(f"los {los} but the sight line {p}-{e} cuts the obstacle {depth!r} deep")

        reward = rewards["pursuer"]
        if not (math.isfinite(reward) and rewards["evader"] == -reward):
            self.fail(f"rewards {rewards} are not finite and zero-sum")
        outcome = infos["pursuer"]["outcome"]
        star = config.terminate_in_star and in_star(*p, config.corner_angle)
        if not los:
            expected = ("escaped", True, False, 0.0)
        elif star:
            expected = (
                "pursuer_in_star",
                True,
                False,
                (config.max_cycles - self.steps + 1) * config.dt,
            )
        elif self.steps >= config.max_cycles:
            expected = ("timeout", False, True, config.dt)
        else:
            expected = (None, False, False, config.dt)
        for agent in ("pursuer", "evader"):
            got = (infos[agent]["outcome"], terminations[agent], truncations[agent])
            if got != expected[:3]:
                self.fail(f"{agent}: outcome, terminated, truncated {got}, expected {expected[:3]}")
        if abs(reward - expected[3]) > ROUNDING * abs(expected[3]):
            self.fail(f"pursuer reward {reward!r} for outcome {outcome}, expected {expected[3]!r}")
        ended = outcome is not None
        if (not self.game.agents) != ended:
            self.fail(f"agents {self.game.agents} after outcome {outcome}")
        if infos["pursuer"]["time"] != self.steps * config.dt:
            self.fail(f"time {infos['pursuer']['time']!r} after {self.steps} steps")

    def _positions(self, infos: dict) -> dict[str, tuple[float, float]]:
        return {agent: infos["pursuer"][f"{agent}_position"] for agent in ("pursuer", "evader")}

    def _check_observations(self, observations: dict, infos: dict) -> None:
        # Plain floats, not numpy calls: this runs twice a step. A NaN fails every comparison,
        # so the bounds check covers finiteness; both agents get the same observation.
        observation = observations["pursuer"]
        space = self.game.observation_space("pursuer")
        if observation.shape != space.shape or observation.dtype != space.dtype:
            self.fail(f"observation {observation!r} is not of the Box's shape and dtype")
        values = observation.tolist()
        bounds = zip(values, self.low, self.high, strict=True)
        if not all(low <= value <= high for value, low, high in bounds):
            self.fail(f"observation {values} outside its Box or not finite")
        if observations["evader"].tobytes() != observation.tobytes():
            self.fail("the two agents' observations differ")
        for agent in ("pursuer", "evader"):
            info = infos[agent]
            numbers = (*info["pursuer_position"], *info["evader_position"], info["time"])
            if not all(math.isfinite(v) for v in numbers):
                self.fail(f"{agent}: non-finite info {info}")
            if values[9] != float(info["los"]):
                self.fail(f"{agent}: observed sight {values[9]} but info {info}")

    def _check_places(self) -> None:
        half, alpha = self.config.arena_half_width, self.config.corner_angle
        for agent, (x, y) in self.positions.items():
            if not max(abs(x), abs(y)) < half:
                self.fail(f"{agent} at {(x, y)} is not inside the arena of half-width {half}")
            if not clearance(x, y, alpha) > 0.0:
                self.fail(f"{agent} at {(x, y)} is in the obstacle")


# --- what the fuzzer draws ------------------------------------------------------------------------


def _log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def _within(rng: np.random.Generator, low: float, high: float) -> float:
    """A value of [low, high]: one of its ends one time in ten, else log-uniform."""
    pick = rng.random()
    if pick < 0.05:
        return low
    if pick < 0.1:
        return high
    return _log_uniform(rng, low, high)


def draw_config(rng: np.random.Generator) -> dict[str, Any]:
    """Constructor arguments from anywhere in the space GameConfig accepts."""
    pick = rng.random()
    if pick < 0.1:  # the narrowest wedges, the widest, and near them
        alpha = MIN_CORNER_ANGLE * (1.0 + _log_uniform(rng, 1e-9, 10.0))
    elif pick < 0.2:
        alpha = math.pi - MIN_CORNER_ANGLE * (1.0 + _log_uniform(rng, 1e-9, 10.0))
    else:
        alpha = rng.uniform(MIN_CORNER_ANGLE, math.pi - MIN_CORNER_ANGLE)
    half = _within(rng, *ARENA_HALF_WIDTH_RANGE)
    # A step's move per arena size is what matters most: draw it, then split it into speed * dt.
    move = half * _log_uniform(rng, 1e-4, 1e4) if rng.random() < 0.8 else None
    dt = _within(rng, *DT_RANGE)
    speeds = []
    for _ in range(2):
        speed = move / dt if move is not None else _within(rng, *SPEED_RANGE)
        speeds.append(min(SPEED_RANGE[1], max(SPEED_RANGE[0], speed * rng.uniform(0.5, 2.0))))
    distances = []
    for _ in range(2):
        high = half if rng.random() < 0.2 else half * rng.uniform(0.05, 1.0)
        high = max(high, 2.0 * CONTACT_GAP)
        low = high if rng.random() < 0.05 else high * _log_uniform(rng, 1e-9, 1.0)
        distances.append((low, high))
    return {
        "corner_angle": alpha,
        "pursuer_speed": speeds[0],
        "evader_speed": speeds[1],
        "dt": dt,
        "max_cycles": int(rng.integers(1, 300))
        if rng.random() < 0.9
        else int(10 ** rng.uniform(2, 9)),
        "arena_half_width": half,
        "terminate_in_star": bool(rng.random() < 0.5),
        "pursuer_distance": distances[0],
        "evader_distance": distances[1],
    }


def surface_points(alpha: float, half: float) -> list[tuple[float, float]]:
    """Places where things meet: the corner, the arena's corners, and where each edge meets a wall
    (the pockets), plus a point along each edge and each wall."""
    points = [(0.0, 0.0), (-half, 0.0), (-half / 2, 0.0)]
    for angle in (math.pi + alpha,):
        c, s = math.cos(angle), math.sin(angle)
        reach = half / max(abs(c), abs(s))
        points += [(reach * c, reach * s), (reach * c / 2, reach * s / 2)]
    points += [(sx * half, sy * half) for sx in (-1, 1) for sy in (-1, 1)]
    points += [(half, 0.3 * half), (0.2 * half, -half), (-0.4 * half, half)]
    return points


def draw_position(rng: np.random.Generator, alpha: float, half: float) -> tuple[float, float]:
    """A point a few CONTACT_GAP to a few units from a place where surfaces meet."""
    places = surface_points(alpha, half)
    x, y = places[int(rng.integers(len(places)))]
    reach = _log_uniform(rng, 0.5 * CONTACT_GAP, half)
    angle = rng.uniform(0.0, 2.0 * math.pi)
    return (x + reach * math.cos(angle), y + reach * math.sin(angle))


Policy = Callable[[tuple[float, float]], Any]


def draw_policy(rng: np.random.Generator, alpha: float, half: float) -> Policy:
    """How one agent acts in an episode, from its own position."""
    kind = int(rng.integers(6))
    if kind == 0:
        return lambda _: rng.uniform(-1.0, 1.0, 2)
    if kind == 1:  # long commands, to 1e300
        return lambda _: rng.uniform(-1.0, 1.0, 2) * 10.0 ** rng.uniform(0.0, 300.0)
    if kind == 2:  # at a place where surfaces meet, a little off it so that it keeps pushing
        tx, ty = surface_points(alpha, half)[int(rng.integers(len(surface_points(alpha, half))))]
        jitter = rng.normal(0.0, 0.01, 2)
        return lambda position: [tx - position[0] + jitter[0], ty - position[1] + jitter[1]]
    if kind == 3:  # a fixed heading, into and along whatever it meets
        heading = rng.normal(size=2)
        return lambda _: heading
    if kind == 4:  # along an edge or against it, switching sides now and then
        edge = math.pi + alpha * int(rng.integers(2))
        along = (math.cos(edge), math.sin(edge))
        return lambda _: [along[0] * rng.choice((-1, 1)) + rng.normal(0, 0.3), along[1]]
    return lambda _: [0.0, 0.0] if rng.random() < 0.9 else rng.uniform(-1e-12, 1e-12, 2)


# --- one episode ----------------------------------------------------------------------------------


@dataclass
class Tally:
    steps: int = 0
    episodes: int = 0
    refused_starts: int = 0
    failures: list[str] = field(default_factory=list)


def _check_refused_start(game: Any, options: dict, error: ValueError) -> str | None:
    """A reset refusal must be for a start within CONTACT_GAP of a surface, or out of sight."""
    config = game.config
    near = False
    for agent in ("pursuer", "evader"):
        if agent in options:
            x, y = options[agent]
            wall = config.arena_half_width - max(abs(x), abs(y))
            near |= min(wall, clearance(x, y, config.corner_angle)) < CONTACT_GAP * (1 + 1e-6)
    hidden = "do not see each other" in str(error) or "no random start" in str(error)
    return None if near or hidden else f"reset refused {options}: {error}"


def run_episode(rng: np.random.Generator, tally: Tally, episode_seed: int) -> None:
    kwargs = draw_config(rng)
    game = parallel_env(**kwargs)
    alpha, half = game.config.corner_angle, game.config.arena_half_width
    options: dict[str, tuple[float, float]] = {}
    for agent in ("pursuer", "evader"):
        if rng.random() < 0.5:
            options[agent] = draw_position(rng, alpha, half)
    try:
        observations, infos = game.reset(seed=episode_seed, options=options)
    except ValueError as error:
        tally.refused_starts += 1
        problem = _check_refused_start(game, options, error)
        if problem:
            tally.failures.append(f"{kwargs}: {problem}")
        return
    checker = StepChecker(game)
    checker.start(observations, infos)
    policies = {agent: draw_policy(rng, alpha, half) for agent in ("pursuer", "evader")}
    history = [({}, infos["pursuer"])]
    while game.agents and checker.steps < MAX_EPISODE_STEPS:
        positions = checker.positions
        actions = {agent: policies[agent](positions[agent]) for agent in ("pursuer", "evader")}
        result = game.step(actions)
        history.append((actions, result[4]["pursuer"]))
        checker.step(actions, result)
    tally.steps += checker.steps
    tally.episodes += 1
    if tally.episodes % REPLAY_EVERY == 0:
        replay = parallel_env(**kwargs)
        again = [replay.reset(seed=episode_seed, options=options)[1]["pursuer"]]
        again += [replay.step(actions)[4]["pursuer"] for actions, _ in history[1:]]
        if again != [info for _, info in history]:
            checker.fail("a replay with the same seed, start and actions differs")
    for failure in checker.failures:
        tally.failures.append(f"{kwargs} seed {episode_seed} options {options}: {failure}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="how long to fuzz, > 0")
    parser.add_argument("--seed", type=int, default=0, help="seed of everything drawn, >= 0")
    parser.add_argument(
        "--total-timesteps", type=int, default=10**12, help="stop after this many env steps, >= 1"
    )
    parser.add_argument("--show", type=int, default=5, help="failures printed in full, >= 0")
    parser.add_argument(
        "--report-every", type=float, default=60.0, help="seconds between tallies, > 0"
    )
    args = parser.parse_args(argv)
    for name, seconds in (("--seconds", args.seconds), ("--report-every", args.report_every)):
        if not seconds > 0:  # also rejects nan
            parser.error(f"{name} must be > 0, got {seconds}")
    for name, value, least in (
        ("--seed", args.seed, 0),
        ("--total-timesteps", args.total_timesteps, 1),
        ("--show", args.show, 0),
    ):
        if value < least:
            parser.error(f"{name} must be a whole number >= {least}, got {value}")
    rng = np.random.default_rng(args.seed)
    tally = Tally()
    begin = time.perf_counter()
    next_report = begin + args.report_every
    while time.perf_counter() - begin < args.seconds and tally.steps < args.total_timesteps:
        run_episode(rng, tally, int(rng.integers(2**31)))
        if time.perf_counter() > next_report:
            next_report += args.report_every
            print(f"  {tally.steps} steps, {len(tally.failures)} failures so far", flush=True)
    elapsed = time.perf_counter() - begin
    print(
        f"fuzz_env seed {args.seed}: {tally.steps} steps in {tally.episodes} episodes "
        f"({tally.refused_starts} starts refused) in {elapsed:.0f} s, "
        f"{len(tally.failures)} failures"
    )
    for failure in tally.failures[: args.show]:
        print(" ", failure)
    return 1 if tally.failures else 0


if __name__ == "__main__":
    sys.exit(main())
