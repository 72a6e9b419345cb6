"""Loading a model never runs code from it (`training.sb3.model_files`), at every entry point that
takes a model path: real small SB3 models written by the project's own scripts into tmp_path, then
tampered with the way an attacker would: a pickled payload SB3's own loader runs."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import shlex
import zipfile
from pathlib import Path
from typing import NamedTuple

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC

from training import self_play, train_evader, train_pursuer
from training.evaluation import evaluate, plots, score_cards
from training.sb3.model_files import load_model

# 2 envs x 128 steps per PPO rollout: each model trains in a second or two.
TINY = [
    "--n-envs", "2", "--n-steps", "128", "--batch-size", "64", "--n-epochs", "2",
    "--eval-every", "0", "--no-progress-bar", "--checkpoint-every", "256",
]  # fmt: skip


class Payload:
    """What an attacker pickles: unpickling it runs a shell command that creates `marker`."""

    def __init__(self, marker: Path) -> None:
        self.command = f"touch {shlex.quote(str(marker))}"

    def __reduce__(self) -> tuple:
        return (os.system, (self.command,))


class PLAIN(NamedTuple):
    """A data entry written as plain JSON, not as a pickle."""

    value: object


def rewrite_zip(source: Path, target: Path, replace: dict[str, bytes]) -> Path:
    """A copy of the zip `source` at `target` with the members in `replace` swapped."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            new.writestr(name, replace.get(name, old.read(name)))
    return target


def with_entry(source: Path, target: Path, key: str, value: object) -> Path:
    """`source` with the data JSON's `key` set to `value`."""
    with zipfile.ZipFile(source) as archive:
        data = json.loads(archive.read("data"))
    data[key] = value
    return rewrite_zip(source, target, {"data": json.dumps(data).encode()})


def serialized(marker: Path) -> dict[str, str]:
    """A data entry as SB3 writes a pickled one, carrying the payload."""
    pickled = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    return {":type:": "<class 'function'>", ":serialized:": pickled}


def tampered_weights(source: Path, target: Path, marker: Path) -> Path:
    """`source` whose policy.pth is a torch file whose pickle carries the payload."""
    buffer = io.BytesIO()
    torch.save({"mlp_extractor.policy_net.0.weight": Payload(marker)}, buffer)
    return rewrite_zip(source, target, {"policy.pth": buffer.getvalue()})


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A PPO evader (corner features, checkpoints) and a SAC pursuer (canonical frame)."""
    root = tmp_path_factory.mktemp("models")
    ppo = train_evader.main(
        [*TINY, "--total-timesteps", "256", "--runs-dir", str(root), "--experiment", "ppo"]
    )
    sac = train_pursuer.main(
        [
            *TINY, "--total-timesteps", "200", "--runs-dir", str(root), "--experiment", "sac",
            "--algorithm", "sac", "--learning-starts", "100", "--evader", "plan_aware",
        ]
    )  # fmt: skip
    return {"ppo": ppo.model_path, "sac": sac.model_path}


def observations(n: int = 64) -> np.ndarray:
    """Fixed observations over both halves of the game, the canonical frame's range included."""
    obs = np.random.default_rng(7).uniform(-1.4, 1.4, (n, 10)).astype(np.float32)
    obs[:, 8] = np.linspace(0.0, 1.0, n)
    obs[:, 9] = 1.0
    return obs


@pytest.mark.parametrize(("name", "cls"), [("ppo", PPO), ("sac", SAC)])
def test_safe_load_is_the_model_sb3_loads(models, name, cls) -> None:
    # SB3's own loader (which unpickles) on our own trusted file is the reference.
    reference = cls.load(models[name], device="cpu")
    model = load_model(models[name])
    obs = observations()
    expected, _ = reference.predict(obs, deterministic=True)
    actions, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actions, expected)
    for key, tensor in reference.policy.state_dict().items():
        assert torch.equal(model.policy.state_dict()[key], tensor), key
    assert model.num_timesteps == reference.num_timesteps > 0
    assert model.corner_tracking == reference.corner_tracking
    assert model.policy_kwargs == reference.policy_kwargs
    assert model.observation_space == reference.observation_space
    assert model.action_space == reference.action_space
    # What a resumed run trains with: the learning rate, the optimizer's state, PPO's clipping.
    assert model.lr_schedule(0.5) == reference.lr_schedule(0.5)
    optimizers = ["policy.optimizer"] if name == "ppo" else ["actor.optimizer", "critic.optimizer"]
    for attribute in optimizers:
        mine = model.get_parameters()[attribute]["state"]
        theirs = reference.get_parameters()[attribute]["state"]
        assert mine.keys() == theirs.keys() and mine
        for k in theirs:
            assert torch.equal(mine[k]["exp_avg"], theirs[k]["exp_avg"])
    if name == "ppo":
        assert model.clip_range(0.5) == reference.clip_range(0.5) == 0.2
    else:
        assert model.train_freq == reference.train_freq
        assert model.log_ent_coef.item() == reference.log_ent_coef.item()


def test_the_payload_is_live_under_sb3s_own_loader(models, tmp_path: Path) -> None:
    # The attack reproduced, so that the tests below test something: SB3's own loader runs it.
    marker = tmp_path / "PWNED"
    evil = with_entry(models["ppo"], tmp_path / "evil.zip", "lr_schedule", serialized(marker))
    PPO.load(evil, device="cpu")
    assert marker.exists()


def test_a_rebuilt_entry_carrying_the_payload_loads_without_running_it(models, tmp_path) -> None:
    marker = tmp_path / "PWNED"
    for key in ("lr_schedule", "_last_obs", "ep_info_buffer", "clip_range"):
        value = {**serialized(marker), "value_schedule": "ConstantSchedule(val=0.2)"}
        evil = with_entry(models["ppo"], tmp_path / f"{key}.zip", key, value)
        model = load_model(evil)
        assert model.num_timesteps == 256
    assert not marker.exists()


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("surprise", None, "needs its entry 'surprise' (a <class 'function'>) unpickled"),
        ("learning_rate", PLAIN("fast"), "its learning_rate 'fast' is no number"),
        ("env", PLAIN("os:system"), "carries an 'env' entry"),
        (
            "policy_kwargs",
            {"features_extractor_class": "<class 'posix.system'>"},
            "policy_kwargs['features_extractor_class'] is <class 'posix.system'>",
        ),
        ("policy_class", {"__module__": "evil"}, "its policy_class is from 'evil'"),
        ("observation_space", {"_shape": [12]}, "its observation_space has shape (12,)"),
    ],
)
def test_an_entry_that_needs_unpickling_is_refused(models, tmp_path, key, value, message) -> None:
    marker = tmp_path / "PWNED"
    entry = value.value if isinstance(value, PLAIN) else {**serialized(marker), **(value or {})}
    evil = with_entry(models["ppo"], tmp_path / "evil.zip", key, entry)
    with pytest.raises(ValueError) as err:
        load_model(evil)
    assert message in str(err.value) and "\n" not in str(err.value)
    assert not marker.exists()


def test_tampered_weights_are_refused(models, tmp_path: Path) -> None:
    marker = tmp_path / "PWNED"
    for name in ("ppo", "sac"):
        evil = tampered_weights(models[name], tmp_path / f"{name}.zip", marker)
        with pytest.raises(ValueError, match="not plain tensors") as err:
            load_model(evil)
        assert "weights_only=False" not in str(err.value)
    assert not marker.exists()


def test_a_schedule_only_unpickling_could_restore_is_refused_for_training_only(
    models, tmp_path, capsys
) -> None:
    marker = tmp_path / "PWNED"
    obs = observations()
    expected, _ = load_model(models["ppo"]).predict(obs, deterministic=True)
    for key in ("learning_rate", "clip_range"):
        evil = with_entry(models["ppo"], tmp_path / f"{key}.zip", key, serialized(marker))
        # Acting never reads a schedule: a placeholder stands in, and the model plays the same.
        actions, _ = load_model(evil).predict(obs, deterministic=True)
        np.testing.assert_array_equal(actions, expected)
        # Training on would: --resume refuses the file, before anything is written.
        runs = tmp_path / "runs"
        argv = [*TINY, "--total-timesteps", "512", "--runs-dir", str(runs), "--resume", str(evil)]
        with pytest.raises(SystemExit) as err:
            train_evader.main(argv)
        assert err.value.code == 2 and not runs.exists()
        message = capsys.readouterr().err
        assert f"its {key} is no constant schedule" in message and "training on needs it" in message
    assert not marker.exists()


def test_a_model_trained_elsewhere_loads_and_acts_as_sb3_loads_it(tmp_path: Path) -> None:
    # Someone else's models, made with plain SB3 on the registered Gymnasium env: a ReLU
    # network with a learning-rate schedule (a function, pickled), and a default SAC.
    env = gymnasium.make("corner_env/CornerTrackingEvader-v1")
    made = [
        PPO(
            "MlpPolicy", env, n_steps=64, batch_size=32, learning_rate=lambda f: 3e-4 * f,
            policy_kwargs={"net_arch": [16], "activation_fn": torch.nn.ReLU}, seed=1, device="cpu",
        ),
        SAC("MlpPolicy", env, seed=1, device="cpu"),
    ]  # fmt: skip
    obs = observations()
    for k, model in enumerate(made):
        path = tmp_path / f"model_{k}.zip"
        model.save(path)
        loaded = load_model(path)
        assert type(loaded) is type(model)
        expected, _ = model.predict(obs, deterministic=True)
        np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)
        assert loaded.policy_kwargs == model.policy_kwargs


def entry_points(evil: Path, runs: Path, role: str) -> list[tuple[object, list[str]]]:
    """Every command line that takes a model path, given the file `evil` of `role`."""
    train = [*TINY, "--total-timesteps", "512", "--runs-dir", str(runs)]
    rounds = [*TINY, "--rounds", "1", "--steps-per-round", "256", "--runs-dir", str(runs)]
    pursuer_side = [
        (evaluate, ["--pursuer", str(evil), "--evader", "plan_aware", "--episodes", "1"]),
        (train_evader, [*train, "--pursuer", str(evil)]),
        (train_pursuer, [*train, "--resume", str(evil)]),
        (self_play, [*rounds, "--scripted-pursuer", str(evil)]),
        (plots, ["trajectories", "--pursuer", str(evil), "--episodes", "1"]),
        (score_cards, ["--pursuer", str(evil), "--first", "1"]),
    ]
    evader_side = [
        (evaluate, ["--pursuer", "analytic", "--evader", str(evil), "--episodes", "1"]),
        (train_pursuer, [*train, "--evader", str(evil)]),
        (train_evader, [*train, "--resume", str(evil)]),
        (self_play, [*rounds, "--scripted-evader", str(evil)]),
        (plots, ["trajectories", "--evader", str(evil), "--episodes", "1"]),
        (score_cards, ["--evader", str(evil), "--first", "1"]),
        (score_cards, ["--pursuer", "analytic", "--opponents", str(evil), "--first", "1"]),
    ]
    return pursuer_side if role == "pursuer" else evader_side


@pytest.mark.parametrize("attack", ["entry", "weights"])
@pytest.mark.parametrize(("name", "role"), [("ppo", "evader"), ("sac", "pursuer")])
def test_every_entry_point_refuses_the_payload(models, tmp_path, capsys, attack, name, role):
    marker = tmp_path / "PWNED"
    if attack == "entry":
        evil = with_entry(models[name], tmp_path / "evil.zip", "surprise", serialized(marker))
    else:
        evil = tampered_weights(models[name], tmp_path / "evil.zip", marker)
    runs = tmp_path / "runs"
    for module, argv in entry_points(evil, runs, role):
        with pytest.raises(SystemExit) as err:
            module.main(argv)
        assert err.value.code == 2, module.__name__
        message = capsys.readouterr().err.strip()
        assert "refused" in message and str(evil) in message, (module.__name__, message)
        assert message.count("\n") == 0, message
    assert not marker.exists()
    assert not runs.exists()  # refused before any run folder was made


def test_every_entry_point_plays_a_model_whose_rebuilt_entry_carries_the_payload(
    models, tmp_path: Path
) -> None:
    # lr_schedule is rebuilt, not unpickled: the model is usable, and the payload never runs.
    marker = tmp_path / "PWNED"
    evil = with_entry(models["ppo"], tmp_path / "evil.zip", "lr_schedule", serialized(marker))
    runs = tmp_path / "runs"
    train = [*TINY, "--runs-dir", str(runs)]
    evaluate.main(["--pursuer", "analytic", "--evader", str(evil), "--episodes", "1"])
    train_pursuer.main([*train, "--total-timesteps", "256", "--evader", str(evil)])
    assert train_evader.main([*train, "--total-timesteps", "512", "--resume", str(evil)]).timesteps
    out = tmp_path / "trajectories.png"
    plots.main(["trajectories", "--evader", str(evil), "--episodes", "1", "--out", str(out)])
    assert out.exists() and len(list(runs.iterdir())) == 2
    score_cards.main(["--evader", str(evil), "--first", "1"])
    assert not marker.exists()
