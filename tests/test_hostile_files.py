"""Files built to break the tools end in one line (status 2) naming the file, refused before any
work and without reading more than a bounded amount: zip bombs, encrypted or oddly compressed
members, deeply nested JSON, RLlib tensors that are views of a tiny storage or of another dtype,
edited suites, unusable `--json` paths, a disk that fills during a checkpoint, and resumes of
models or runs whose files say what the command line would refuse. Each hostile file is small and
built here, from a real model the project's own script trains in tmp_path."""

from __future__ import annotations

import errno
import io
import json
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import torch
from stable_baselines3 import PPO

from training import train_evader
from training.evaluation import evaluate, score_cards
from training.files import MAX_JSON_DEPTH, WriteError, parse_json, write_atomically
from training.rllib.players import RLlibPlayer, weights_path
from training.sb3.model_files import MAX_MODEL_INFLATED_BYTES, load_model

REPO = Path(__file__).resolve().parents[1]
TINY = [
    "--n-envs", "2", "--n-steps", "128", "--batch-size", "64", "--n-epochs", "2",
    "--eval-every", "0", "--no-progress-bar", "--checkpoint-every", "256",
]  # fmt: skip
DEEP = "[" * 100_000 + "]" * 100_000  # nested far past Python's recursion limit


@pytest.fixture(scope="module")
def evader_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("evader")
    argv = [*TINY, "--total-timesteps", "256", "--runs-dir", str(root), "--experiment", "named"]
    return train_evader.main(argv).model_path


def one_line_error(capsys: pytest.CaptureFixture, call, *args) -> str:
    """Run `call(*args)`, which must exit with status 2; its stderr, checked to be one line."""
    with pytest.raises(SystemExit) as exited:
        call(*args)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    return err


def evaluate_evader(capsys: pytest.CaptureFixture, spec: Path) -> str:
    return one_line_error(
        capsys, evaluate.main, ["--pursuer", "analytic", "--evader", str(spec), "--episodes", "1"]
    )


def copy_zip(source: Path, target: Path, replace: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        for name in old.namelist():
            new.writestr(name, replace.get(name, old.read(name)))
    return target


# Where a member's fields sit in its local header and in its central directory entry.
FIELDS = {"flags": (6, 8, "<H"), "method": (8, 10, "<H"), "size": (22, 24, "<I")}


def patch_member(path: Path, member: str, field: str, value: int) -> Path:
    """The zip at `path` with `field` of `member` set to `value` in both of its headers: what a
    hand-made file can claim that zipfile would never write."""
    raw = bytearray(path.read_bytes())
    local, central, fmt = FIELDS[field]
    with zipfile.ZipFile(io.BytesIO(bytes(raw))) as archive:
        offset = archive.getinfo(member).header_offset
    struct.pack_into(fmt, raw, offset + local, value)
    entry = struct.unpack_from("<I", raw, len(raw) - 22 + 16)[0]  # the central directory
    while True:
        name_length, extra, comment = struct.unpack_from("<HHH", raw, entry + 28)
        if raw[entry + 46 : entry + 46 + name_length].decode() == member:
            break
        entry += 46 + name_length + extra + comment
    struct.pack_into(fmt, raw, entry + central, value)
    path.write_bytes(bytes(raw))
    return path


def bomb(source: Path, target: Path, inflated: int) -> Path:
    """`source` whose policy.pth is `inflated` zero bytes, deflated to a small fraction."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name != "policy.pth":
                new.writestr(name, old.read(name))
        info = zipfile.ZipInfo("policy.pth")
        info.compress_type = zipfile.ZIP_DEFLATED
        with new.open(info, "w") as member:  # streamed: the zeros are never all in memory
            chunk = bytes(2**22)
            for _ in range(inflated // len(chunk)):
                member.write(chunk)
    return target


def test_a_zip_bomb_is_refused_by_its_stated_size(evader_model, tmp_path, capsys) -> None:
    inflated = MAX_MODEL_INFLATED_BYTES + 2**24
    bad = bomb(evader_model, tmp_path / "bomb.zip", inflated)
    assert bad.stat().st_size < inflated / 100
    err = evaluate_evader(capsys, bad)
    stated = sum(i.file_size for i in zipfile.ZipFile(bad).infolist())  # policy.pth's and the rest
    assert stated > inflated
    assert f"inflates to {stated} bytes, more than a model's {MAX_MODEL_INFLATED_BYTES}" in err


def test_a_member_inflating_past_its_stated_size_is_refused(evader_model, tmp_path) -> None:
    bad = bomb(evader_model, tmp_path / "liar.zip", 2**24)
    patch_member(bad, "policy.pth", "size", 1000)  # zipfile reads no more than it states
    with pytest.raises(ValueError, match=r"'.*liar.zip' is not a readable zip: .*CRC"):
        load_model(bad)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("flags", 0x1, "its member 'data' is encrypted: refused"),
        ("method", 99, "its member 'data' uses compression method 99, not stored or deflated"),
    ],
)
def test_members_zipfile_cannot_read_are_refused(
    evader_model, tmp_path, capsys, field, value, message
) -> None:
    bad = patch_member(copy_zip(evader_model, tmp_path / "bad.zip", {}), "data", field, value)
    assert message in evaluate_evader(capsys, bad)


def test_deep_json_in_a_models_data_is_refused(evader_model, tmp_path, capsys) -> None:
    bad = copy_zip(evader_model, tmp_path / "deep.zip", {"data": DEEP.encode()})
    assert f"data nests deeper than {MAX_JSON_DEPTH} levels: refused" in evaluate_evader(
        capsys, bad
    )


def test_json_nesting_is_bounded_below_the_recursion_limit() -> None:
    nested = "[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH
    assert parse_json(nested, "x") == json.loads(nested)
    for deeper in ("[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1), DEEP):
        with pytest.raises(ValueError, match=f"x nests deeper than {MAX_JSON_DEPTH} levels"):
            parse_json(deeper, "x")


# --------------------------------------------------------------------------------------------
# Exported RLlib modules


def write_export(folder: Path, tensors: dict[str, torch.Tensor]) -> Path:
    path = folder / "evader.rllib.json"
    path.write_text(json.dumps({"format": 1, "role": "evader", "activations": ["tanh", "linear"]}))
    torch.save(tensors, weights_path(path))
    return path


def layers(hidden: int = 8, dtype: torch.dtype = torch.float32) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    shapes = {
        "0.weight": (hidden, 10),
        "0.bias": (hidden,),
        "1.weight": (4, hidden),
        "1.bias": (4,),
    }
    return {k: torch.randn(s, generator=g).to(dtype) for k, s in shapes.items()}


def test_an_export_of_expanded_views_is_refused(tmp_path, capsys) -> None:
    # Every tensor a stride-0 view of one number: a 1e8-wide layer in a file of a few KB.
    wide = 10**8
    one = torch.zeros(1)
    views = {
        "0.weight": one.expand(wide, 10),
        "0.bias": one.expand(wide),
        "1.weight": one.expand(4, wide),
        "1.bias": one.expand(4),
    }
    path = write_export(tmp_path, views)
    assert weights_path(path).stat().st_size < 10_000
    err = evaluate_evader(capsys, path)
    assert f"tensor '0.weight' of shape {(wide, 10)} is a view of a smaller storage" in err


@pytest.mark.parametrize("dtype", [torch.float64, torch.int32, torch.bool, torch.complex64])
def test_an_export_of_another_dtype_is_refused_at_load(tmp_path, dtype) -> None:
    path = write_export(tmp_path, layers(dtype=dtype))
    with pytest.raises(ValueError, match=rf"tensor '0.weight' is {dtype}, not float32: refused"):
        RLlibPlayer(path)


def test_an_export_of_meta_tensors_is_refused_at_load(tmp_path) -> None:
    path = write_export(
        tmp_path, {k: torch.empty_like(v, device="meta") for k, v in layers().items()}
    )
    with pytest.raises(ValueError, match=r"tensor '0\.weight' holds no data on the CPU: refused"):
        RLlibPlayer(path)


def test_a_deep_rllib_json_is_refused(tmp_path, capsys) -> None:
    path = write_export(tmp_path, layers())
    RLlibPlayer(path)  # the export is good but for its JSON
    path.write_text(DEEP)
    assert "nests deeper than" in evaluate_evader(capsys, path)


# --------------------------------------------------------------------------------------------
# Suites


def edited_suite(folder: Path, edit) -> Path:
    data = json.loads(score_cards.suite_path("default").read_text())
    edit(data)
    path = folder / "default.json"
    path.write_text(json.dumps(data, indent=1) + "\n")
    return path


@pytest.mark.parametrize(
    "edit",
    [
        lambda data: data["game"].update(dt=1e3),
        lambda data: data["starts"][7].update(tf_star=data["starts"][7]["tf_star"] * 1.5),
    ],
    ids=["dt", "tf_star"],
)
def test_an_edited_suite_is_refused(tmp_path, edit) -> None:
    edited_suite(tmp_path, edit)
    with pytest.raises(ValueError, match=r"default.json' cannot be read: its SHA-256 is .*edited"):
        score_cards.read_suite("default", tmp_path)


def test_the_shipped_suites_check_out() -> None:
    for name in score_cards.RECIPES:
        assert score_cards.read_suite(name, first=1).name == name


def test_a_deep_suite_is_refused_in_one_line(tmp_path) -> None:
    (tmp_path / "default.json").write_text(DEEP)
    with pytest.raises(ValueError, match="cannot be read"):
        score_cards.read_suite("default", tmp_path)


# --------------------------------------------------------------------------------------------
# Output paths and writes


def test_evaluate_checks_its_json_path_before_the_evaluation(tmp_path, capsys) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for path, message in [
        (tmp_path, "is a folder, not a file to write"),
        (blocker / "report.json", f"{str(blocker)!r} is not a folder"),
    ]:
        argv = ["--episodes", "1", "--json", str(path)]
        err = one_line_error(capsys, evaluate.main, argv)
        assert "json: " in err and message in err
    assert sorted(tmp_path.iterdir()) == [blocker]


def test_benchmark_checks_its_output_paths_before_the_suites(tmp_path, capsys) -> None:
    argv = ["--pursuer", "analytic", "--first", "1", "--markdown", str(tmp_path)]
    assert "markdown: " in one_line_error(capsys, score_cards.main, argv)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path) -> None:
    target = tmp_path / "report.json"
    target.write_text("old")

    def half_then_disk_full(temporary: Path) -> None:
        temporary.write_text("ne")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(WriteError, match=r"cannot write '.*report.json': No space left on device"):
        write_atomically(target, half_then_disk_full)
    assert target.read_text() == "old" and sorted(tmp_path.iterdir()) == [target]


def test_a_disk_full_during_a_checkpoint_leaves_no_truncated_checkpoint(
    tmp_path, capsys, monkeypatch
) -> None:
    real_save = PPO.save

    def save_half_then_disk_full(self, path, *args, **kwargs):
        real_save(self, path, *args, **kwargs)
        if "_steps" in Path(path).name:  # checkpoints only: the disk fills during the first
            data = Path(path).read_bytes()
            Path(path).write_bytes(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(PPO, "save", save_half_then_disk_full)
    runs = tmp_path / "runs"
    argv = [*TINY, "--total-timesteps", "512", "--runs-dir", str(runs)]
    err = one_line_error(capsys, train_evader.main, argv)
    assert "ppo_256_steps.zip': No space left on device" in err
    (run,) = runs.iterdir()
    assert list((run / "checkpoints").iterdir()) == []  # neither the truncated file nor its temp


# --------------------------------------------------------------------------------------------
# Resuming


def resume(tmp_path: Path, model: Path) -> list[str]:
    """A resume of `model` that leaves the inherited settings (experiment, evaluation) to it."""
    tiny = [a for a in TINY if a not in ("--eval-every", "0")]
    return [
        *tiny, "--total-timesteps", "512", "--runs-dir", str(tmp_path / "runs"),
        "--resume", str(model),
    ]  # fmt: skip


def test_a_resume_of_nan_weights_is_refused_before_anything_is_written(
    evader_model, tmp_path, capsys
) -> None:
    with zipfile.ZipFile(evader_model) as archive:
        state = torch.load(io.BytesIO(archive.read("policy.pth")), weights_only=True)
    name = next(k for k in state if k.endswith("weight"))
    state[name][0, 0] = float("nan")
    buffer = io.BytesIO()
    torch.save(state, buffer)
    bad = copy_zip(evader_model, tmp_path / "nan.zip", {"policy.pth": buffer.getvalue()})
    err = one_line_error(capsys, train_evader.main, resume(tmp_path, bad))
    assert f"its tensor {name!r} is not finite: refused" in err
    assert not (tmp_path / "runs").exists()


def test_a_resume_of_a_nan_gamma_is_refused_before_anything_is_written(
    evader_model, tmp_path, capsys
) -> None:
    with zipfile.ZipFile(evader_model) as archive:
        data = json.loads(archive.read("data"))
    data["gamma"] = float("nan")  # json writes NaN, and reads it back
    bad = copy_zip(evader_model, tmp_path / "nan.zip", {"data": json.dumps(data).encode()})
    err = one_line_error(capsys, train_evader.main, resume(tmp_path, bad))
    assert "its gamma is nan: refused" in err
    assert not (tmp_path / "runs").exists()


def resumable_copy(evader_model: Path, folder: Path, **run_settings: object) -> Path:
    """A copy of the evader's run folder whose config.json has `run_settings` in its run."""
    folder.mkdir()
    model = folder / "model.zip"
    model.write_bytes(evader_model.read_bytes())
    config = json.loads((evader_model.parent / "config.json").read_text())
    config["args"]["run"].update(run_settings)
    (folder / "config.json").write_text(json.dumps(config))
    return model


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"eval_episodes": 10**9}, "eval_episodes must be a whole number in [0, 10000]"),
        ({"eval_every": -5}, "eval_every must be a whole number >= 0, got -5"),
        ({"eval_episodes": 1e9}, "eval_episodes must be a int, got 1000000000.0"),
        ({"experiment": "../up"}, "experiment must be letters, digits"),
    ],
)
def test_a_resumed_config_out_of_range_is_refused_as_the_command_line_would(
    evader_model, tmp_path, capsys, settings, message
) -> None:
    model = resumable_copy(evader_model, tmp_path / "old", **settings)
    err = one_line_error(capsys, train_evader.main, resume(tmp_path, model))
    assert f"resume {str(model)!r}: its config.json: {message}" in err
    assert not (tmp_path / "runs").exists()


def test_a_deep_resumed_config_is_refused(evader_model, tmp_path, capsys) -> None:
    model = resumable_copy(evader_model, tmp_path / "old")
    (model.parent / "config.json").write_text(DEEP)
    err = one_line_error(capsys, train_evader.main, resume(tmp_path, model))
    assert "config.json" in err and "nests deeper than" in err
    assert not (tmp_path / "runs").exists()


def test_the_command_line_refuses_what_a_config_may_not_give(capsys, tmp_path) -> None:
    argv = [*TINY, "--eval-every", "256", "--eval-episodes", str(10**9)]
    err = one_line_error(capsys, train_evader.main, [*argv, "--runs-dir", str(tmp_path)])
    assert "eval_episodes must be a whole number in [0, 10000], got 1000000000" in err


def test_a_resume_of_a_resume_keeps_the_experiment_name(evader_model, tmp_path) -> None:
    assert evader_model.parent.name.startswith("named__")
    first = train_evader.main(resume(tmp_path, evader_model))
    assert first.run_dir.name.startswith("named__")
    again = [*TINY, "--total-timesteps", "768", "--runs-dir", str(tmp_path / "again")]
    second = train_evader.main([*again, "--resume", str(first.model_path)])
    assert second.run_dir.name.startswith("named__"), second.run_dir
    config = json.loads((second.run_dir / "config.json").read_text())
    assert config["args"]["run"]["experiment"] == "named"


# --------------------------------------------------------------------------------------------
# The train extra missing


def test_a_missing_train_extra_is_one_line_naming_the_install_command(tmp_path) -> None:
    # As `pip install -e .` leaves it: tqdm (one of the extra's) not importable.
    (tmp_path / "sitecustomize.py").write_text("import sys\nsys.modules['tqdm'] = None\n")
    env = {"PYTHONPATH": f"{tmp_path}:{REPO}", "PATH": "/usr/bin:/bin"}
    done = subprocess.run(
        [sys.executable, "-m", "training.evaluation.evaluate", "--episodes", "1"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr == (
        "error: training needs tqdm, from the train extra: from the clone, run "
        '`pip install -e ".[train]"`\n'
    )
    assert done.stdout == ""
