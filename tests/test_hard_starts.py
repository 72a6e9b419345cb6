"""The curriculum of hard starts (`training.layers.starts.HardStarts`): how episodes are rated,
which starts the buffer keeps, how often each is replayed, and that the vector env reports every
ended episode before its game restarts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import training.layers.starts as starts_module
from corner_env import GameConfig
from corner_env.vector import TwoRoleVectorEnv
from policies import plan_pursuit
from policies.starts import BatchedWinnableStarts
from training.args import GameArgs
from training.layers.starts import HardStarts
from training.layers.vec_envs import make_vec_env

REPO = Path(__file__).resolve().parents[1]
CONFIG = GameConfig()
N = 6


def _fresh(seed: int = 0) -> BatchedWinnableStarts:
    return BatchedWinnableStarts(CONFIG, N, seed=seed)


def _ended(escapes: list[float | None]) -> dict[str, np.ndarray]:
    """Final infos of episodes that escaped at the given times (None: never escaped)."""
    return {
        "time": np.array([CONFIG.horizon if t is None else t for t in escapes]),
        "outcome": np.array(["timeout" if t is None else "escaped" for t in escapes], object),
    }


def _tf(pursuer: np.ndarray, evader: np.ndarray) -> float:
    return plan_pursuit(tuple(pursuer), tuple(evader)).tracking_time


def test_with_no_share_every_start_is_the_fresh_samplers() -> None:
    """Share 0: the starts are `BatchedWinnableStarts`' draws bit for bit, records or not."""
    hard, fresh = HardStarts(_fresh(), "pursuer", 0.0, seed=0), _fresh()
    for k, games in enumerate((np.arange(N), np.array([1, 4]), np.array([0, 2, 5]))):
        got = hard.draw(games, seed=7 if k == 2 else None)
        want = fresh.draw(games, seed=7 if k == 2 else None)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)
        hard.record(games, _ended([0.5] * games.size))  # hard ones, kept but never replayed
    assert hard.shortfalls.size > 0


@pytest.mark.parametrize("role", ["pursuer", "evader"])
def test_each_episode_is_rated_by_its_shortfall_from_the_optimum(role: str) -> None:
    """The kept shortfall is 1 - T / t_f* for a pursuer and T / t_f* - 1 for an evader (t_f*
    planned here, T the horizon where the evader never escaped); starts at or past the optimum
    are not kept."""
    hard = HardStarts(_fresh(), role, 0.0, seed=0)
    pursuers, evaders = hard.draw(np.arange(N))
    tf = np.array([_tf(p, e) for p, e in zip(pursuers, evaders, strict=True)])
    escapes: list[float | None] = [0.5 * tf[0], 0.9 * tf[1], 1.5 * tf[2], None, tf[4], 2 * tf[5]]
    hard.record(np.arange(N), _ended(escapes))
    tracked = np.array([CONFIG.horizon if t is None else t for t in escapes])
    shortfall = 1 - tracked / tf if role == "pursuer" else tracked / tf - 1
    kept = np.flatnonzero(shortfall > 1e-12)
    assert hard.shortfalls.size == kept.size
    np.testing.assert_allclose(hard.shortfalls, shortfall[kept], rtol=1e-12)
    np.testing.assert_array_equal(hard.starts[:, :2], pursuers[kept])
    np.testing.assert_array_equal(hard.starts[:, 2:], evaders[kept])
    np.testing.assert_allclose(hard.values, tf[kept], rtol=1e-12)


def test_replays_come_from_the_buffer_in_proportion_to_shortfall() -> None:
    """Share 1: every start is a kept one, each drawn about as often as its share of the total
    shortfall (1 : 3 here, over 3,000 draws)."""
    hard = HardStarts(_fresh(), "pursuer", 1.0, seed=0)
    pursuers, evaders = hard.draw(np.arange(2))
    tf = [_tf(p, e) for p, e in zip(pursuers, evaders, strict=True)]
    hard.record(np.arange(2), _ended([0.9 * tf[0], 0.7 * tf[1]]))
    counts = np.zeros(2)
    for _ in range(500):
        drawn, _ = hard.draw(np.arange(N))
        counts += [(drawn == pursuers[k]).all(axis=1).sum() for k in range(2)]
    assert counts.sum() == 500 * N
    assert counts[1] / counts.sum() == pytest.approx(0.75, abs=0.03)


def test_a_replay_takes_its_newest_rating_and_a_learned_start_is_dropped() -> None:
    """A replayed start that the learner now plays at the optimum gets shortfall 0, so it is no
    longer drawn: the next draws are fresh."""
    hard = HardStarts(_fresh(), "pursuer", 1.0, seed=0)
    pursuers, evaders = hard.draw(np.arange(1))
    hard.record(np.arange(1), _ended([0.5 * _tf(pursuers[0], evaders[0])]))
    again, _ = hard.draw(np.arange(1))
    np.testing.assert_array_equal(again, pursuers)  # the only hard start
    hard.record(np.arange(1), _ended([None]))  # now never escapes: no shortfall
    assert hard.shortfalls.tolist() == [0.0]
    fresh, _ = hard.draw(np.arange(N))
    assert not (fresh == pursuers[0]).all(axis=1).any()


def test_a_full_buffer_keeps_the_hardest_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    """Past its capacity the buffer replaces its easiest start by a harder one, and keeps
    itself when the new one is easier."""
    monkeypatch.setattr(starts_module, "HARD_START_CAPACITY", 3)
    hard = HardStarts(_fresh(), "pursuer", 0.0, seed=0)
    pursuers, evaders = hard.draw(np.arange(N))
    tf = np.array([_tf(p, e) for p, e in zip(pursuers, evaders, strict=True)])
    lacks = np.array([0.2, 0.5, 0.1, 0.05, 0.4, 0.3])
    hard.record(np.arange(N), _ended(list((1 - lacks) * tf)))
    assert sorted(hard.shortfalls.round(12).tolist()) == [0.3, 0.4, 0.5]
    for row, lack in zip(hard.starts, hard.shortfalls, strict=True):
        k = int(np.flatnonzero((pursuers == row[:2]).all(axis=1))[0])
        assert lack == pytest.approx(lacks[k])


def test_the_same_seed_gives_the_same_curriculum() -> None:
    """Two samplers with one seed, told the same ratings, draw the same starts; another seed
    does not."""

    def play(seed: int) -> list[np.ndarray]:
        hard = HardStarts(_fresh(seed), "pursuer", 0.5, seed=seed)
        drawn = []
        for _ in range(6):
            pursuers, evaders = hard.draw(np.arange(N))
            drawn.append(pursuers)
            tf = np.array([_tf(p, e) for p, e in zip(pursuers, evaders, strict=True)])
            hard.record(np.arange(N), _ended(list(0.8 * tf)))
        return drawn

    first, again, other = play(3), play(3), play(4)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, b) for a, b in zip(first, other, strict=True))


class _Recorder:
    """A start sampler that remembers the calls it gets, in order."""

    def __init__(self) -> None:
        self.fresh = _fresh()
        self.calls: list[tuple[str, list[int], Any]] = []

    def draw(self, games: np.ndarray, seed: int | None = None) -> Any:
        self.calls.append(("draw", games.tolist(), None))
        return self.fresh.draw(games, seed)

    def record(self, games: np.ndarray, final_info: dict[str, Any]) -> None:
        self.calls.append(("record", games.tolist(), final_info))


def test_the_vector_env_reports_each_ended_episode_before_its_game_restarts() -> None:
    """`record` gets the games that ended with their last time and outcome (those of the
    step's final infos), then those games are drawn new starts."""
    recorder = _Recorder()
    vector = TwoRoleVectorEnv(N, CONFIG, seed=0, starts=recorder)
    vector.reset()
    ended_games = 0
    # The pursuer stands, the evader runs down past the obstacle: escapes, then the horizon.
    actions = {"pursuer": np.zeros((N, 2)), "evader": np.tile([0.0, -1.0], (N, 1))}
    outcomes = set()
    for _ in range(CONFIG.max_cycles + 50):
        before = len(recorder.calls)
        _, _, terminated, truncated, infos = vector.step(actions)
        new = recorder.calls[before:]
        ended = np.flatnonzero(terminated | truncated).tolist()
        if not ended:
            assert new == []
            continue
        ended_games += len(ended)
        (kind, games, final), (then, drawn, _) = new
        assert (kind, then) == ("record", "draw")
        assert games == drawn == ended
        np.testing.assert_array_equal(final["time"], infos["final_info"]["time"])
        np.testing.assert_array_equal(final["outcome"], infos["final_info"]["outcome"])
        outcomes |= set(final["outcome"].tolist())
    assert ended_games > N
    assert {"escaped", "timeout"} <= outcomes


def test_hard_starts_need_winnable_starts() -> None:
    kwargs: dict[str, Any] = dict(n_envs=2, seed=0, hard_start_share=0.5)
    with pytest.raises(ValueError, match="give --winnable-starts"):
        make_vec_env(
            "pursuer", ("random",), GameArgs(winnable_starts=False), vec_env="batched", **kwargs
        )
    with pytest.raises(ValueError, match=r"hard_start_share must lie in \[0, 1\]"):
        HardStarts(_fresh(), "pursuer", 1.5)


def test_a_share_out_of_range_is_refused_in_one_line(tmp_path: Path) -> None:
    command = [
        sys.executable,
        "-m",
        "training.train_pursuer",
        "--hard-start-share",
        "1.5",
        "--runs-dir",
        str(tmp_path),
    ]
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert "hard_start_share must lie in [0, 1], got 1.5" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())
