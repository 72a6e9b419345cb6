"""The training layers on their two paths: the pymunk env's game batch and the batched engine.

The whole `make_vec_env` stack, every layer included (winnable and hard starts, drawn games, the
canonical frame, heading actions, value shaping, opponent pools), is played over
`corner_env.pymunk_games.PymunkGames` and over `BatchedGame` with the same seeds and actions, and
must give the same games bit for bit (and in worker processes, `--vec-env subproc`). The bulk
start draws are checked against the one-game `draw_winnable_start`, and where the test can, the
layers against something neither path uses: the planner's `plan_pursuit` for the start rule and
the shaping's potential, a mirror-image game for the frame.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper, VecMonitor

from corner_env import GameConfig, SingleAgentEnv
from corner_env.geometry import polar_angle, reflect_across_bisector
from corner_env.starts import START_REDRAWS
from corner_env.vector import RoleVectorEnv, TwoRoleVectorEnv
from corner_env.vector_sb3 import RoleVecEnv
from policies import plan_pursuit
from policies import starts as starts_module
from policies.starts import (
    BatchedWinnableStarts,
    WinnableRule,
    draw_winnable_start,
    draw_winnable_starts,
)
from training import train_evader, train_pursuer
from training.args import GameArgs
from training.layers.game_randomisation import GameDraw
from training.layers.vec_envs import VecCanonicalFrame, VecValueShaping, make_vec_env
from training.layers.wrappers import to_canonical
from training.players.registry import batched_player
from training.sb3.model_files import load_model

CONFIG = GameConfig(corner_angle=1.3, max_cycles=40)  # short games: ends and truncations
DRAW = GameDraw(corner_angle=(0.5, 2.5), evader_speed=(0.3, 1.3))  # the suites' ranges
RULES = [
    (GameConfig(), WinnableRule()),
    (GameConfig(corner_angle=1.2, evader_speed=0.7), WinnableRule(("bar",), 0, 0.0)),
    (GameConfig(corner_angle=2.0), WinnableRule(("corner",), 3, 0.5)),
]


def generators(seeds: range) -> list[np.random.Generator]:
    return [np.random.default_rng(seed) for seed in seeds]


# --- winnable starts ---------------------------------------------------------------------------


@pytest.mark.parametrize(("config", "rule"), RULES)
def test_bulk_starts_are_the_single_samplers_draws_game_by_game(
    config: GameConfig, rule: WinnableRule
) -> None:
    bulk, single = generators(range(6)), generators(range(6))
    pursuers, evaders, values = draw_winnable_starts(bulk, config, rule)
    for k, rng in enumerate(single):
        pursuer, evader, value = draw_winnable_start(rng, config, rule)
        assert (tuple(pursuers[k]), tuple(evaders[k]), values[k]) == (pursuer, evader, value)
        # Each generator is left where the single sampler leaves it: the next draws agree too.
        assert rng.bit_generator.state == bulk[k].bit_generator.state


@pytest.mark.parametrize(("config", "rule"), RULES)
def test_every_drawn_start_passes_the_rule_by_plan_pursuit(
    config: GameConfig, rule: WinnableRule
) -> None:
    pursuers, evaders, values = draw_winnable_starts(generators(range(11, 27)), config, rule)
    game = dict(
        corner_angle=config.corner_angle,
        pursuer_speed=config.pursuer_speed,
        evader_speed=config.evader_speed,
    )
    for p, e, value in zip(pursuers, evaders, values, strict=True):
        plan = plan_pursuit(p, e, **game)
        assert value == plan.tracking_time  # the bulk value is the planner's, bit for bit
        assert 0.0 < plan.tracking_time < config.horizon
        assert plan.tracking_time >= rule.min_value
        assert plan.terminal in rule.terminals
        # The evader still wins from margin_steps of its travel farther out on its ray.
        farther = e * (1.0 + rule.margin_steps * config.evader_speed * config.dt / np.hypot(*e))
        assert not plan_pursuit(p, farther, **game).pursuer_wins


def test_same_seed_same_starts_and_game_g_draws_as_env_g() -> None:
    config, n = GameConfig(), 5
    first = BatchedWinnableStarts(config, n, seed=3).draw(np.arange(n))
    again = BatchedWinnableStarts(config, n, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(first, again.draw(np.arange(n)), strict=True))
    # Reseeding restarts every game's generator; game g's is seeded 3 + g.
    reseeded = again.draw(np.array([4, 1]), seed=3)
    for row, game in enumerate((4, 1)):
        pursuer, evader, _ = draw_winnable_start(np.random.default_rng(3 + game), config)
        assert (tuple(reseeded[0][row]), tuple(reseeded[1][row])) == (pursuer, evader)
    other = BatchedWinnableStarts(config, n, seed=4).draw(np.arange(n))
    assert not np.array_equal(first[0], other[0])
    for bad in (0, 2.0, True):
        with pytest.raises(ValueError, match="n_games must be a whole number >= 1"):
            BatchedWinnableStarts(config, bad, seed=0)  # type: ignore[arg-type]


def test_a_failed_draw_leaves_every_generator_as_it_was(monkeypatch: pytest.MonkeyPatch) -> None:
    # t_f* in [0.999 H, H) is as good as never drawn: every game runs out of batches.
    config = GameConfig(max_cycles=20)
    sampler = BatchedWinnableStarts(config, 3, WinnableRule(min_value=0.999), seed=0)
    before = [rng.bit_generator.state for rng in sampler._rngs]
    monkeypatch.setattr(starts_module, "MAX_START_BATCHES", 2)
    with pytest.raises(ValueError, match="no start the evader wins"):
        sampler.draw(np.arange(3))
    assert [rng.bit_generator.state for rng in sampler._rngs] == before


class ListedStarts:
    """A start sampler that hands out given starts per game, in order."""

    def __init__(self, starts: dict[int, list[tuple[tuple, tuple]]]) -> None:
        self.starts = {game: list(queue) for game, queue in starts.items()}
        self.seeds: list[int | None] = []

    def draw(self, games: np.ndarray, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        self.seeds.append(seed)
        picked = [self.starts[int(game)].pop(0) for game in games]
        return (
            np.array([p for p, _ in picked], dtype=float).reshape(-1, 2),
            np.array([e for _, e in picked], dtype=float).reshape(-1, 2),
        )


BLOCKED = ((1.0, -3.0), (-3.0, 1.0))  # the obstacle (third quadrant at pi/2) between them
SEEN = [((3.0, -4.0), (2.0, 3.0)), ((4.0, -1.0), (3.0, 2.0)), ((2.0, -5.0), (4.0, 4.0))]


def test_a_start_the_engine_refuses_is_drawn_again_for_that_game_only() -> None:
    sampler = ListedStarts({0: [SEEN[0]], 1: [BLOCKED, BLOCKED, SEEN[1]], 2: [SEEN[2]]})
    envs = TwoRoleVectorEnv(3, GameConfig(), seed=0, starts=sampler)
    envs.reset(seed=9)
    for game, (pursuer, evader) in enumerate(SEEN):
        assert tuple(envs.games.pursuer_start[game]) == pursuer
        assert tuple(envs.games.evader_start[game]) == evader
    assert sampler.seeds == [9, None, None]  # the reset's seed, then game 1's two redraws
    broken = ListedStarts({0: [BLOCKED] * (START_REDRAWS + 1)})
    with pytest.raises(ValueError, match=f"refused {START_REDRAWS} starts in a row"):
        TwoRoleVectorEnv(1, seed=0, starts=broken).reset()
    with pytest.raises(ValueError, match=r"starts must have draw\(games, seed\)"):
        TwoRoleVectorEnv(1, starts=object())  # type: ignore[arg-type]


def test_the_gymnasium_vector_env_starts_its_games_from_the_sampler() -> None:
    config, n = GameConfig(), 3
    opponent = batched_player("analytic", "pursuer", config, n, 0)
    starts = BatchedWinnableStarts(config, n, seed=8)
    envs = RoleVectorEnv("evader", opponent, n_games=n, config=config, starts=starts)
    _, infos = envs.reset()
    for game in range(n):
        pursuer, evader, _ = draw_winnable_start(np.random.default_rng(8 + game), config)
        assert tuple(infos["pursuer_position"][game]) == pursuer
        assert tuple(infos["evader_position"][game]) == evader


def test_starts_given_to_reset_win_over_the_sampler_which_is_reseeded() -> None:
    sampler = BatchedWinnableStarts(GameConfig(), 2, seed=0)
    envs = TwoRoleVectorEnv(2, GameConfig(), seed=0, starts=sampler)
    pursuers, evaders = np.array([s[0] for s in SEEN[:2]]), np.array([s[1] for s in SEEN[:2]])
    envs.reset(seed=5, options={"pursuer": pursuers, "evader": evaders})
    assert np.array_equal(envs.games.pursuer_start, pursuers)
    # The sampler's generators are those of seed 5 now: game 1's is seeded 6.
    drawn = sampler.draw(np.array([1]))
    assert tuple(drawn[0][0]) == draw_winnable_start(np.random.default_rng(6), GameConfig())[0]


# --- the whole stack against make_vec_env's DummyVecEnv ----------------------------------------


def play(venv: Any, steps: int, seed: int = 1) -> tuple[list, int]:
    """The venv's reset and `steps` steps of random actions (the same for every venv), and for
    the batched engine how many game steps began with the pursuer above the corner."""
    rng = np.random.default_rng(seed)
    results = [venv.reset()]
    engine = venv.unwrapped
    upper = 0
    for _ in range(steps):
        if isinstance(engine, RoleVecEnv):
            where = engine.games.pursuer
            alpha = engine.config.corner_angle
            upper += int(np.sum(polar_angle(where[:, 0], where[:, 1], alpha) > alpha))
        actions = rng.uniform(-1.2, 1.2, (venv.num_envs, 2)).astype(np.float32)
        results.append(venv.step(actions))
    return results, upper


POOL = ["plan_aware", "corner_rush", "random"]
# Every layer of the training stack, on each role: (role, opponents, make_vec_env's options).
LAYERS = {
    "evader_defaults": ("evader", ["analytic"], {}),
    "pursuer_defaults": ("pursuer", POOL, {"canonical_frame": True}),
    "hard_starts": ("pursuer", POOL, {"canonical_frame": True, "hard_start_share": 0.5}),
    "drawn_games_evader": ("evader", ["analytic"], {"game_draw": DRAW}),
    "drawn_games_pursuer": ("pursuer", POOL, {"canonical_frame": True, "game_draw": DRAW}),
}  # fmt: skip


def same_info(info: dict[str, Any], reference: dict[str, Any]) -> None:
    """An ended game's info on both paths: every entry, the episode's return and length
    (its "t" is the wall clock's)."""
    assert info.keys() == reference.keys()
    for key, ours in info.items():
        theirs = reference[key]
        if key == "episode":
            ours, theirs = (ours["r"], ours["l"]), (theirs["r"], theirs["l"])
        assert np.array_equal(ours, theirs), key


@pytest.mark.parametrize("layers", sorted(LAYERS))
def test_the_pymunk_env_and_the_engine_play_the_same_training_games(layers: str) -> None:
    """The training stack (winnable starts, heading actions, value shaping, and per case the
    canonical frame, a pool, hard starts, drawn games) over the pymunk env's game batch and over
    the engine: the same games, bit for bit. (Every start is a start sampler's: the starts a
    batch draws itself, without winnable starts, are each batch's own draws.)"""
    same_training_games(layers, "pymunk")


@pytest.mark.parametrize("layers", ["drawn_games_pursuer", "hard_starts"])
def test_the_pymunk_env_in_worker_processes_plays_the_same_training_games(layers: str) -> None:
    """As above, the pymunk envs stepped in worker processes (`--vec-env subproc`)."""
    same_training_games(layers, "subproc")


def same_training_games(layers: str, kind: str) -> None:
    """Play the `LAYERS` case `layers` on `kind` and on the engine; assert the same games."""
    role, opponents, extra = LAYERS[layers]
    game = GameArgs(max_cycles=40)
    options = dict(n_envs=4, seed=5, heading_actions=True, shaping_gamma=0.99, **extra)
    pymunk = make_vec_env(role, opponents, game, vec_env=kind, **options)
    batched = make_vec_env(role, opponents, game, vec_env="batched", **options)
    (ours, upper), (theirs, _) = play(batched, 200), play(pymunk, 200)
    assert np.array_equal(ours[0], theirs[0])
    ends = truncations = 0
    for (obs, rewards, dones, infos), (ref_obs, ref_rewards, ref_dones, ref_infos) in zip(
        ours[1:], theirs[1:], strict=True
    ):
        assert np.array_equal(obs, ref_obs)
        assert np.array_equal(rewards, ref_rewards)
        assert np.array_equal(dones, ref_dones)
        for g in np.flatnonzero(dones):
            ends += 1
            truncations += ref_infos[g]["TimeLimit.truncated"]
            same_info(infos[g], ref_infos[g])
    assert pymunk.unwrapped.games.configs == batched.unwrapped.games.configs
    assert ends >= 8 and truncations >= 1
    assert upper >= 50 or role == "evader"  # the pursuer's canonical frame reflected games
    if "game_draw" in extra:
        assert len(set(batched.unwrapped.games.configs)) == 4  # a game per game
    pymunk.close()


# --- value shaping -----------------------------------------------------------------------------

SCRIPTED = {"pursuer": "corner_rush", "evader": "analytic"}  # the opponent of each role


def batched_shaped(role: str, config: GameConfig, gamma: float, rule: Any, n: int = 4) -> Any:
    other = "evader" if role == "pursuer" else "pursuer"
    opponent = batched_player(SCRIPTED[role], other, config, n, 5)
    starts = None if rule is None else BatchedWinnableStarts(config, n, rule, seed=5)
    venv = RoleVecEnv(role, opponent, n_games=n, config=config, seed=5, starts=starts)
    return VecValueShaping(VecMonitor(venv), role, gamma)


@pytest.mark.parametrize("drawn", [False, True])
def test_value_shaping_telescopes_to_the_start_value_by_plan_pursuit(drawn: bool) -> None:
    """With gamma = 1 an episode's shaping terms sum to V(end) - V(start) = -V(start): V is 0
    after a termination, and min(t_f*, H - t) = 0 at the horizon. The pursuer's games start
    where the env draws them, so t_f* = inf (V = H) happens too. With drawn games, V is each
    game's own (its corner and speeds)."""
    config, n = GameConfig(max_cycles=30), 6
    if drawn:
        game = GameArgs(max_cycles=30, winnable_starts=False)
        envs = make_vec_env(
            "pursuer", ["corner_rush"], game, n_envs=n, seed=5, vec_env="batched",
            shaping_gamma=1.0, game_draw=DRAW,
        )  # fmt: skip
    else:
        envs = batched_shaped("pursuer", config, 1.0, None, n)
    envs.reset()
    games = envs.engine.games

    def start_value(g: int) -> float:
        c = games.configs[g]
        plan = plan_pursuit(
            games.pursuer_start[g], games.evader_start[g], corner_angle=c.corner_angle,
            pursuer_speed=c.pursuer_speed, evader_speed=c.evader_speed,
        )  # fmt: skip
        return min(plan.tracking_time, config.horizon)

    starts = [start_value(g) for g in range(n)]
    sums = np.zeros(n)
    rng = np.random.default_rng(2)
    checked = won_by_pursuer = 0
    for _ in range(150):
        _, _, dones, _ = envs.step(rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32))
        sums += envs.shaping
        for g in np.flatnonzero(dones):
            assert sums[g] == pytest.approx(-starts[g], abs=1e-9)
            checked += 1
            won_by_pursuer += starts[g] == config.horizon
            sums[g], starts[g] = 0.0, start_value(g)
    assert checked >= 10 and won_by_pursuer >= 1
    assert len(set(games.configs)) == (n if drawn else 1)


def test_value_shaping_refuses_what_it_cannot_shape() -> None:
    class DoubledRewards(VecEnvWrapper):
        def reset(self) -> np.ndarray:
            return self.venv.reset()

        def step_wait(self) -> Any:
            observations, rewards, dones, infos = self.venv.step_wait()
            return observations, 2 * rewards, dones, infos

    config = GameConfig()
    engine = RoleVecEnv("evader", batched_player("analytic", "pursuer", config, 2, 0), n_games=2)
    shaped = VecValueShaping(DoubledRewards(engine), "evader", 0.99)
    shaped.reset()
    with pytest.raises(ValueError, match="put reward wrappers outside VecValueShaping"):
        shaped.step(np.zeros((2, 2), np.float32))
    single = DummyVecEnv([lambda: SingleAgentEnv("evader", config=config)])
    with pytest.raises(TypeError, match=r"VecValueShaping needs a RoleVecEnv \(a game batch\)"):
        VecValueShaping(single, "evader", 0.99)


# --- the canonical frame -----------------------------------------------------------------------

ALPHA = 1.2  # a corner whose bisector (0.6 rad) is no axis of the arena's box
UPPER = ((-3.0, 2.5), (2.0, 3.0))  # a pursuer above the corner, an evader in its sight


def mirror(point: tuple[float, float]) -> tuple[float, float]:
    x, y = reflect_across_bisector(point, ALPHA)
    return float(x), float(y)


def test_a_stack_of_observations_goes_to_the_canonical_frame_row_by_row() -> None:
    """`to_canonical` of an (N, 10) stack: each row as the single form gives it, and reflected
    exactly where the pursuer's polar angle exceeds the corner angle (just above it too)."""
    angles = np.array([ALPHA + 1e-3, (ALPHA + math.pi) / 2, -0.5, ALPHA - math.pi + 1e-3, 3.1])
    rng = np.random.default_rng(0)
    rows = rng.uniform(-0.5, 0.5, (len(angles), 10)).astype(np.float32)
    rows[:, 0], rows[:, 1] = 0.3 * np.cos(angles), 0.3 * np.sin(angles)
    canonical, mirrored = to_canonical(rows, ALPHA)
    assert mirrored.tolist() == (angles > ALPHA).tolist()
    for row, single_row, flag in zip(rows, canonical, mirrored, strict=True):
        single, single_flag = to_canonical(row, ALPHA)
        assert np.array_equal(single, single_row) and single_flag is bool(flag)
    after = polar_angle(canonical[:, 0], canonical[:, 1], ALPHA)
    assert (after <= 0.0).all()  # every pursuer in the lower component now


def test_canonical_frame_plays_a_start_and_its_mirror_image_as_one_game() -> None:
    config = GameConfig(corner_angle=ALPHA)
    (p, e), spare = UPPER, SEEN[0]
    sampler = ListedStarts({0: [UPPER, spare], 1: [(mirror(p), mirror(e)), spare]})
    opponent = batched_player("corner_rush", "evader", config, 2, 0)
    engine = RoleVecEnv("pursuer", opponent, n_games=2, config=config, starts=sampler)
    envs = VecCanonicalFrame(engine)
    assert envs.observation_space.high[0] == pytest.approx(math.sqrt(2.0))
    observations = envs.reset()
    assert float(polar_angle(*p, ALPHA)) > ALPHA  # game 0 is the reflected one
    np.testing.assert_allclose(observations[0], observations[1], atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1.0, 1.0, 2).astype(np.float32)
        observations, rewards, dones, _ = envs.step(np.array([action, action]))
        assert not dones.any(), "the episode should outlast the 30 steps compared"
        assert envs.observation_space.contains(observations[0])
        np.testing.assert_allclose(observations[0], observations[1], atol=1e-6)
        assert rewards[0] == rewards[1]
        # The one canonical action moved the real pursuers as mirror images.
        for world in (engine.games.pursuer, engine.games.evader):
            np.testing.assert_allclose(mirror(tuple(world[0])), world[1], atol=1e-6)


# --- the training scripts ----------------------------------------------------------------------

BATCHED = [
    "--vec-env", "batched", "--n-envs", "8", "--n-steps", "32", "--batch-size", "128",
    "--n-epochs", "1", "--eval-episodes", "2", "--no-progress-bar", "--checkpoint-every", "256",
]  # fmt: skip


def test_the_scripts_train_on_the_batched_engine_with_their_defaults(tmp_path: Path) -> None:
    """Winnable starts, value shaping, heading actions, corner features, and for the pursuer
    the canonical frame and a pool of evaders: all on by default, all batched. Same seed, same
    model; checkpoints, evaluations and --resume work as on the DummyVecEnv."""

    def evader(steps: int, runs: str, *extra: str) -> Any:
        argv = [*BATCHED, "--total-timesteps", str(steps), "--eval-every", "256"]
        return train_evader.main([*argv, "--runs-dir", str(tmp_path / runs), *extra])

    first, again = evader(512, "first"), evader(512, "again")
    weights = load_model(first.model_path).policy.state_dict()
    for name, tensor in load_model(again.model_path).policy.state_dict().items():
        assert torch.equal(tensor, weights[name]), name
    rows = (first.run_dir / "eval.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in rows[1:]] == ["256", "512"]
    assert len(list((first.run_dir / "checkpoints").iterdir())) == 2
    resumed = evader(768, "resumed", "--resume", str(first.model_path))
    assert resumed.timesteps == 768
    pursuer = train_pursuer.main(
        [*BATCHED, "--total-timesteps", "256", "--eval-every", "0", "--runs-dir", str(tmp_path)]
    )
    assert load_model(pursuer.model_path).corner_tracking["canonical_frame"] is True


def test_with_drawn_games_each_game_is_seen_in_the_canonical_frame_of_its_own_corner() -> None:
    """Every observation (the terminal ones too) has its pursuer at a polar angle of at most its
    own game's corner angle, and the games it reflected play mirror images of their moves."""
    n = 6
    envs = make_vec_env(
        "pursuer", ["corner_rush"], GameArgs(max_cycles=30), n_envs=n, seed=3, vec_env="batched",
        canonical_frame=True, game_draw=DRAW,
    )  # fmt: skip
    games = envs.unwrapped.games

    def below_the_corner(observation: np.ndarray, config: GameConfig) -> bool:
        alpha = config.corner_angle
        return bool(polar_angle(observation[0], observation[1], alpha) <= alpha + 1e-6)

    observations = envs.reset()
    rng = np.random.default_rng(4)
    reflected = ends = 0
    for _ in range(100):
        playing = games.configs
        for g in range(n):
            assert below_the_corner(observations[g], playing[g])
            alpha = playing[g].corner_angle
            reflected += bool(polar_angle(*games.pursuer[g], alpha) > alpha)
        observations, _, dones, infos = envs.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))
        for g in np.flatnonzero(dones):
            ends += 1
            assert below_the_corner(infos[g]["terminal_observation"], playing[g])
    assert reflected >= 50 and ends >= n and len(set(games.configs)) == n
