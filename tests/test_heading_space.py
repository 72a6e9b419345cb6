"""The heading learner's action space (`training.layers.wrappers.heading_space`): SB3 clips a
policy's action to it before the env sees it, so in the env's box a mean outside it loses its
direction; `--heading-bound` widens it, the model records it, and every model loads and resumes in
the space it was trained in."""

from __future__ import annotations

import json
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from training import train_pursuer
from training.args import WIDE_HEADING_BOUND, AlgoArgs, GameArgs
from training.layers.vec_envs import make_vec_env
from training.layers.wrappers import as_heading
from training.players.model_players import PolicyPlayer
from training.sb3.model_files import load_model, saved_heading_bound

REPO = Path(__file__).resolve().parents[1]
# The mean of the shipped pursuer at its worst start, in the canonical frame: 55 degrees.
MEAN = (1.6579272, 2.389542)
WIDE = WIDE_HEADING_BOUND


def _heading_model(bound: float, vec_env: str) -> object:
    env = make_vec_env(
        "pursuer",
        ("random",),
        GameArgs(winnable_starts=False),
        n_envs=2,
        seed=0,
        vec_env=vec_env,  # type: ignore[arg-type]
        heading_actions=True,
        heading_bound=bound,
    )
    model = AlgoArgs(batch_size=32, n_steps=16).build(env, 0, None)
    with torch.no_grad():  # a policy whose mean is MEAN wherever it is
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.copy_(torch.tensor(MEAN))
    model.corner_tracking = {"role": "pursuer", "algorithm": "ppo", "heading_actions": True}
    return model


def _degrees(action: np.ndarray) -> float:
    return math.degrees(math.atan2(float(action[1]), float(action[0])))


@pytest.mark.parametrize("vec_env", ["dummy", "batched"])
def test_the_env_box_turns_a_mean_outside_it_into_the_diagonal_and_the_wide_one_keeps_it(
    vec_env: str,
) -> None:
    """The heading played from the mean (1.66, 2.39): 45 degrees in the env's box (both
    components clipped to 1), its own 55.2 degrees in a box of half-width 1000; played by
    `PolicyPlayer`, as evaluation plays it, and as the vec env's heading wrapper sees it."""
    observation = np.zeros(10, np.float32)
    observation[:4] = (0.5, -0.2, 0.3, 0.4)
    want = _degrees(np.array(MEAN))
    for bound, heading in ((1.0, 45.0), (WIDE, want)):
        model = _heading_model(bound, vec_env)
        assert model.action_space.high.tolist() == [bound, bound]
        played = PolicyPlayer(model).act(observation)
        assert _degrees(played) == pytest.approx(heading, abs=1e-4)
        action, _ = model.predict(observation, deterministic=True)
        assert _degrees(as_heading(action)) == pytest.approx(heading, abs=1e-4)


def _train(tmp_path: Path, *extra: str) -> Path:
    argv = [
        "--total-timesteps",
        "512",
        "--n-envs",
        "16",
        "--n-steps",
        "32",
        "--batch-size",
        "256",
        "--eval-every",
        "0",
        "--no-progress-bar",
        "--evader",
        "random",
        "--runs-dir",
        str(tmp_path),
        *extra,
    ]
    return train_pursuer.main(argv).model_path


def _bound(path: Path) -> float:
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read("data"))["corner_tracking"]["heading_bound"]


def test_a_model_records_its_heading_space_loads_and_resumes_in_it(tmp_path: Path) -> None:
    """`--heading-bound 1000` trains in the wide box and says so; a run resumed from it, given
    no bound, trains there too, and one given another bound is refused in one line."""
    path = _train(tmp_path / "new", "--heading-bound", str(WIDE))
    assert _bound(path) == WIDE
    assert load_model(path).action_space.high.tolist() == [WIDE] * 2
    more = ("--resume", str(path), "--total-timesteps", "1024")
    resumed = _train(tmp_path / "resumed", *more)
    assert _bound(resumed) == WIDE
    assert load_model(resumed).action_space.high.tolist() == [WIDE] * 2
    with pytest.raises(SystemExit) as refused:
        _train(tmp_path / "refused", *more, "--heading-bound", "10")
    assert refused.value.code == 2


def test_by_default_the_pursuer_acts_in_the_envs_box(tmp_path: Path) -> None:
    path = _train(tmp_path)
    assert _bound(path) == 1.0
    assert load_model(path).action_space.high.tolist() == [1.0, 1.0]


def test_a_model_from_before_the_entry_loads_and_resumes_in_the_envs_box(tmp_path: Path) -> None:
    """The shipped pursuer has no heading_bound: it loads in the box it was trained in, and a
    run resumed from it trains there (SB3 refuses a model on an env of another action space)."""
    shipped = tmp_path / "pursuer_default.zip"
    shutil.copy(REPO / "models" / "pursuer_default.zip", shipped)
    assert load_model(shipped).action_space.high.tolist() == [1.0, 1.0]
    done = int(load_model(shipped).num_timesteps)
    more = ("--resume", str(shipped), "--total-timesteps", str(done + 1))
    resumed = _train(tmp_path / "runs", *more)
    assert _bound(resumed) == 1.0
    assert load_model(resumed).action_space.high.tolist() == [1.0, 1.0]


@pytest.mark.parametrize("bound", ["1000", -1.0, 0.5, 1e7, True, float("nan")])
def test_a_saved_heading_bound_that_is_no_number_in_range_is_refused(bound: object) -> None:
    with pytest.raises(ValueError, match=r"heading_bound must be a number in \[1, 1e6\]"):
        saved_heading_bound({"heading_bound": bound})


@pytest.mark.parametrize("bound", ["0.5", "2e6", "nan"])
def test_a_heading_bound_out_of_range_is_refused_in_one_line(
    bound: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as refused:
        _train(tmp_path, "--heading-bound", bound)
    assert refused.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "heading_bound must lie in [1, 1e+06]" in err and len(err.splitlines()) == 1
    assert not any(tmp_path.iterdir())
