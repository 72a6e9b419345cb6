"""The kind of game a config describes (`corner_env.config.Scenario`), and who refuses which kind.

The analytic players, their batched twins, the winnable starts, the score cards and the training
and evaluation commands solve only the game with unlimited sensing; each refuses a finite sensing
range by name, and the players that need no game value play it in both engines alike.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from corner_env import CornerRushEvader, GameConfig, StarSeekingPursuer, parallel_env
from corner_env.batched import BatchedGame
from corner_env.config import Scenario
from corner_env.rules import OUTCOMES
from corner_env.world import sees, sight_blocker
from policies import DominantPursuer, PlanAwareEvader, RandomEvader, ShadowSeekingEvader
from policies.batched_players import (
    BatchedCornerRushEvader,
    BatchedDominantPursuer,
    BatchedPlanAwareEvader,
    BatchedRandomEvader,
)
from policies.players import StraightEvader
from policies.starts import draw_winnable_start
from policies.value import SOLVED, check_solved
from training.args import GameArgs
from training.cli import parse
from training.evaluation import evaluate
from training.evaluation.plots import TrajectoryArgs
from training.self_play import SelfPlayArgs
from training.train_evader import TrainEvaderArgs
from training.train_pursuer import TrainPursuerArgs

SHORT = GameConfig(sensing_range=3.0)
UNLIMITED = "solves the corner game with unlimited sensing (sensing_range = inf)"
GOT = "got the corner game with sensing range 3 (sensing_range = 3.0)"


def test_a_config_names_its_scenario() -> None:
    assert GameConfig().scenario == Scenario() == SOLVED
    assert GameConfig().scenario.name == "corner"
    assert SHORT.scenario == Scenario(sensing_range=3.0) != SOLVED
    assert SHORT.scenario.name == "corner_sensing_range"
    assert SHORT.scenario.obstacles == ("wedge",) and SHORT.scenario.dynamics == "holonomic"
    assert str(SHORT.scenario) == GOT.removeprefix("got ")
    # Every other field leaves the kind of game as it is.
    assert GameConfig(corner_angle=0.7, evader_speed=1.3, max_cycles=9).scenario == SOLVED


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("obstacles", ("wedge", "wedge"), "obstacles must be"),
        ("dynamics", "car", "dynamics must be 'holonomic'"),
        ("sensing_range", 0.0, "sensing_range must be a positive number"),
    ],
)
def test_a_scenario_the_engines_do_not_build_is_refused(
    field: str, value: object, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario(**{field: value})


# Each player that refuses, by the name its refusal gives, and how to build it.
REFUSING: list[tuple[str, Callable[[GameConfig], Any]]] = [
    ("DominantPursuer", DominantPursuer),
    ("DominantPursuer", lambda config: DominantPursuer(config, feedback=True)),
    ("PlanAwareEvader", PlanAwareEvader),
    ("ShadowSeekingEvader", ShadowSeekingEvader),
    ("BatchedDominantPursuer", lambda config: BatchedDominantPursuer(config, 3)),
    ("BatchedPlanAwareEvader", lambda config: BatchedPlanAwareEvader(config, 3)),
]


@pytest.mark.parametrize(("name", "build"), REFUSING)
def test_the_analytic_players_refuse_a_finite_sensing_range(
    name: str, build: Callable[[GameConfig], Any]
) -> None:
    with pytest.raises(ValueError) as refusal:
        build(SHORT)
    assert str(refusal.value) == f"{name} {UNLIMITED}, {GOT}"
    build(GameConfig(sensing_range=math.inf))  # today's game: built as before


def test_the_players_that_need_no_value_take_any_sensing_range() -> None:
    for player in (
        RandomEvader(SHORT, seed=1),
        StraightEvader(SHORT),
        CornerRushEvader(SHORT),
        StarSeekingPursuer(SHORT),
        BatchedCornerRushEvader(SHORT, 2),
        BatchedRandomEvader(SHORT, 2),
    ):
        assert player.config is SHORT


def test_check_solved_names_the_solver() -> None:
    check_solved(GameConfig(corner_angle=2.0), "the planner")
    with pytest.raises(ValueError) as refusal:
        check_solved(SHORT, "the planner")
    assert str(refusal.value) == f"the planner {UNLIMITED}, {GOT}"


def test_winnable_starts_are_refused_in_a_finite_range_game() -> None:
    with pytest.raises(ValueError, match=r"the winnable rule \(starts judged by t_f\*\) solves"):
        evaluate.draw_starts(SHORT, 2, 0, GameArgs().start_rule())
    with pytest.raises(ValueError, match="give --no-winnable-starts with a finite --sensing-range"):
        GameArgs(sensing_range=3.0).config()
    assert GameArgs(sensing_range=3.0, winnable_starts=False).config() == SHORT


def _refusal(capsys: pytest.CaptureFixture[str], cls: type, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_:
        parse(cls, argv, None)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")  # one line, as argparse's errors
    return err[0].removeprefix("error: ")


def test_the_commands_refuse_analytic_players_in_a_finite_range_game(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    short = ["--sensing-range", "3", "--runs-dir", str(tmp_path)]
    free = [*short, "--no-winnable-starts"]
    assert _refusal(capsys, TrainEvaderArgs, short).startswith("winnable_starts judges starts")
    line = _refusal(capsys, TrainEvaderArgs, free)
    assert line == (
        f"pursuer: analytic: DominantPursuer {UNLIMITED}, {GOT}; in this game the pursuer may be "
        f"one of ['star_seeking'] or a saved model"
    )
    teacher = [*free, "--pursuer", "star_seeking", "--imitate", "plan_aware"]
    assert _refusal(capsys, TrainEvaderArgs, teacher).startswith("imitate: plan_aware: Plan")
    line = _refusal(capsys, TrainPursuerArgs, [*free, "--evader", "random"])
    assert line.startswith("eval_evader: plan_aware: PlanAwareEvader")
    assert line.endswith("the evader may be one of ['corner_rush', 'random'] or a saved model")
    line = _refusal(capsys, evaluate.EvaluateArgs, free[:2] + free[-1:])
    assert line.startswith("pursuer: analytic: DominantPursuer")
    scripted = ["--scripted-pursuer", "star_seeking", "--scripted-evader", "random"]
    line = _refusal(capsys, SelfPlayArgs, [*free, *scripted])
    assert line.startswith("each round's closing evaluation: analytic: DominantPursuer")
    line = _refusal(capsys, TrajectoryArgs, [*free[:2], free[-1], "--pursuer", "star_seeking"])
    assert line.startswith("evader: plan_aware: PlanAwareEvader")


def test_rllib_self_play_refuses_analytic_fixed_players_in_a_finite_range_game(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("ray", reason="training.rllib needs the distributed extra")
    from training.rllib.self_play import RLlibArgs

    free = ["--sensing-range", "3", "--no-winnable-starts", "--runs-dir", str(tmp_path)]
    line = _refusal(capsys, RLlibArgs, [*free, "--evader", "shadow_seeking"])
    assert line.startswith("evader: shadow_seeking: ShadowSeekingEvader")
    assert parse(RLlibArgs, [*free, "--evader", "corner_rush"], None).game.config() == SHORT


def test_the_commands_take_a_finite_range_with_players_that_need_no_value(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    free = ["--sensing-range", "3", "--no-winnable-starts", "--runs-dir", str(tmp_path)]
    args = parse(TrainEvaderArgs, [*free, "--pursuer", "star_seeking"], None)
    assert args.game.config() == SHORT
    evaders = ["--evader", "random", "corner_rush", "--eval-evader", "corner_rush"]
    assert parse(TrainPursuerArgs, [*free, *evaders], None).game.config() == SHORT
    out = tmp_path / "eval.json"
    argv = [*free[:3], "--pursuer", "star_seeking", "--evader", "corner_rush"]
    report = evaluate.main([*argv, "--episodes", "3", "--json", str(out)])
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("note: in the corner game with sensing range 3")
    assert "an upper bound on the tracking time a pursuer can guarantee" in first
    assert json.loads(out.read_text())["config"]["sensing_range"] == 3.0
    assert report["summary"]["corner_rush"]["episodes"] == 3


def test_an_evaluation_of_today_s_game_writes_strict_json(tmp_path: Path) -> None:
    starts = evaluate.draw_starts(GameConfig(), 2, 0)
    report = evaluate.evaluate("star_seeking", ["random"], GameConfig(), starts)
    out = tmp_path / "eval.json"
    evaluate.write_json(evaluate.to_json(report), out)  # an infinite range would not be strict
    config = json.loads(out.read_text())["config"]
    assert "sensing_range" not in config  # unlimited: left out, as before the range existed
    assert GameConfig(**config) == GameConfig()
    assert evaluate.bound_note(GameConfig()) is None


def _play_env(config: GameConfig, start: Any, evader: Any) -> tuple[str, int, Any]:
    game = parallel_env(sensing_range=config.sensing_range, terminate_in_star=False)
    pursuer = StarSeekingPursuer(config)
    observations, infos = game.reset(options={"pursuer": start[0], "evader": start[1]})
    steps = 0
    while game.agents:
        actions = {
            "pursuer": pursuer.act(observations["pursuer"]),
            "evader": evader.act(observations["evader"]),
        }
        observations, _, _, _, infos = game.step(actions)
        steps += 1
    info = infos["pursuer"]
    return info["outcome"], steps, (info["pursuer_position"], info["evader_position"])


def _play_batched(config: GameConfig, start: Any, evader: Any) -> tuple[str, int, Any]:
    game = BatchedGame(1, config)
    pursuer = StarSeekingPursuer(config)
    observations = game.reset(pursuer=[start[0]], evader=[start[1]])
    evader.reset(np.array([0]), observations)
    steps = 0
    while game.running[0]:
        step = game.step(pursuer.act(observations[0])[None], evader.act(observations))
        observations = step.observations
        steps += 1
    ending = (tuple(game.pursuer[0].tolist()), tuple(game.evader[0].tolist()))
    return str(OUTCOMES[game.outcome[0]]), steps, ending


def test_a_finite_range_game_plays_alike_in_both_engines() -> None:
    """The star-seeking pursuer against the corner rush and the random evader, in a game of
    sensing range 3 that goes on in S*: the pymunk env and the batched engine end every game
    alike, and every escape is one the obstacle does not explain, or the range does."""
    config = GameConfig(sensing_range=3.0, terminate_in_star=False)
    blocker = sight_blocker(config)
    probe = parallel_env(sensing_range=3.0, terminate_in_star=False)
    starts = []
    for seed in range(4):
        _, infos = probe.reset(seed=seed)
        starts.append((infos["pursuer"]["pursuer_position"], infos["pursuer"]["evader_position"]))
    by_range = 0
    for k, start in enumerate(starts):
        pairs = [
            (CornerRushEvader(config), BatchedCornerRushEvader(config, 1)),
            (RandomEvader(config, seed=k), BatchedRandomEvader(config, 1, seeds=[k])),
        ]
        for single, batched in pairs:
            outcome, steps, (pursuer, evader) = _play_env(config, start, single)
            assert (outcome, steps) == _play_batched(config, start, batched)[:2]
            if outcome == "escaped":
                far = math.dist(pursuer, evader) > config.sensing_range
                assert far or not sees(blocker, tuple(pursuer), tuple(evader))
                by_range += far and sees(blocker, tuple(pursuer), tuple(evader))
    assert by_range > 0  # some escapes are the range's alone: the variant is played


def test_winnable_starts_refuse_a_finite_sensing_range() -> None:
    with pytest.raises(ValueError, match=re.escape(f"the winnable-start rule {UNLIMITED}, {GOT}")):
        draw_winnable_start(np.random.default_rng(0), SHORT)
    draw_winnable_start(np.random.default_rng(0), GameConfig())  # today's game: drawn as before
