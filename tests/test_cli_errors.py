"""The command-line tools end in a one-line error with exit status 2, and write nothing, on bad
model files, unusable folders and a Ctrl-C during start-up. Each case runs the
real `main(argv)` on real files in tmp_path."""

from __future__ import annotations

import csv
import fcntl
import io
import json
import multiprocessing
import os
import pty
import signal
import struct
import subprocess
import sys
import termios
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from training import self_play, train_evader, train_pursuer
from training.args import GameArgs
from training.evaluation import evaluate, score_cards
from training.layers.vec_envs import make_vec_env
from training.sb3 import loop

REPO = Path(__file__).resolve().parents[1]
TINY = [
    "--n-envs", "2", "--n-steps", "128", "--batch-size", "64", "--n-epochs", "2",
    "--eval-every", "0", "--no-progress-bar", "--checkpoint-every", "256",
]  # fmt: skip


@pytest.fixture(scope="module")
def evader_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("evader")
    return train_evader.main(
        [*TINY, "--total-timesteps", "256", "--runs-dir", str(root)]
    ).model_path


def files_under(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*"))


def one_line_error(capsys: pytest.CaptureFixture, call, *args) -> str:
    """Run `call(*args)`, which must exit with status 2; its stderr, checked to be one line."""
    with pytest.raises(SystemExit) as exited:
        try:
            call(*args)
        except KeyboardInterrupt:  # would end the whole test session
            pytest.fail("a Ctrl-C escaped as KeyboardInterrupt")
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    return err


def with_member(source: Path, target: Path, name: str, content: bytes) -> Path:
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for member in old.namelist():
            new.writestr(member, content if member == name else old.read(member))
    return target


def wrong_shapes(source: Path) -> bytes:
    """policy.pth of `source` with every tensor one row longer: well-formed, but not this net."""
    with zipfile.ZipFile(source) as archive:
        state = torch.load(io.BytesIO(archive.read("policy.pth")), weights_only=True)
    buffer = io.BytesIO()
    torch.save({k: torch.cat([v, v[:1]]) if v.ndim else v for k, v in state.items()}, buffer)
    return buffer.getvalue()


@pytest.mark.parametrize("weights", ["garbage", "truncated", "wrong_shapes", "missing"])
def test_evaluate_refuses_garbage_weights(evader_model, tmp_path, capsys, weights) -> None:
    original = zipfile.ZipFile(evader_model).read("policy.pth")
    contents = {
        "garbage": np.random.default_rng(0).bytes(len(original)),
        "truncated": original[: len(original) // 2],
        "wrong_shapes": wrong_shapes(evader_model),
        "missing": b"",
    }
    bad = tmp_path / "bad.zip"
    if weights == "missing":
        with zipfile.ZipFile(evader_model) as old, zipfile.ZipFile(bad, "w") as new:
            for member in old.namelist():
                if member != "policy.pth":
                    new.writestr(member, old.read(member))
    else:
        with_member(evader_model, bad, "policy.pth", contents[weights])
    report = tmp_path / "out" / "eval.json"
    argv = ["--pursuer", "analytic", "--evader", str(bad), "--episodes", "1", "--json", str(report)]
    err = one_line_error(capsys, evaluate.main, argv)
    assert str(bad) in err
    assert "weights_only" not in err  # torch's advice to unpickle anyway is never passed on
    assert files_under(tmp_path) == [bad]


def test_train_evader_refuses_a_runs_dir_that_cannot_be_made(tmp_path, capsys) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    for runs in (blocker, blocker / "runs"):
        argv = [*TINY, "--total-timesteps", "256", "--runs-dir", str(runs)]
        err = one_line_error(capsys, train_evader.main, argv)
        assert f"runs_dir: cannot create {str(runs)!r}: {str(blocker)!r} is not a folder" in err
    assert files_under(tmp_path) == [blocker] and blocker.read_text() == "not a folder"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write in any folder")
def test_train_evader_refuses_a_runs_dir_it_may_not_write_in(tmp_path, capsys) -> None:
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    argv = [*TINY, "--total-timesteps", "256", "--runs-dir", str(locked / "runs")]
    err = one_line_error(capsys, train_evader.main, argv)
    assert "is not writable" in err and not list(locked.iterdir())


@pytest.mark.parametrize(
    ("module", "budget"),
    [
        (train_evader, ["--total-timesteps", "256", "--pursuer"]),
        (self_play, ["--steps-per-round", "256", "--scripted-pursuer"]),
    ],
)
def test_an_evaders_model_is_refused_as_a_pursuer(evader_model, tmp_path, capsys, module, budget):
    argv = [*TINY, "--runs-dir", str(tmp_path), *budget, str(evader_model)]
    err = one_line_error(capsys, module.main, argv)
    assert f"{str(evader_model)!r} was trained as the evader, not as the pursuer" in err
    assert files_under(tmp_path) == []


def test_a_pursuers_pool_refuses_a_model_saved_without_sb3s_data(tmp_path, capsys) -> None:
    # A zip, but not a model: its data entry is no JSON object.
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as archive:
        archive.writestr("data", json.dumps([1, 2, 3]))
    argv = [
        *TINY,
        "--total-timesteps",
        "256",
        "--runs-dir",
        str(tmp_path / "runs"),
        "--evader",
        str(bad),
    ]
    err = one_line_error(capsys, train_pursuer.main, argv)
    assert "is not a stable-baselines3 model zip" in err and files_under(tmp_path) == [bad]


def interrupt_after(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    """Make loop's `name` deliver a real SIGINT (what Ctrl-C sends) as soon as it has run."""
    real = getattr(loop, name)

    def then_ctrl_c(*args, **kwargs):
        result = real(*args, **kwargs)
        signal.raise_signal(signal.SIGINT)
        return result

    monkeypatch.setattr(loop, name, then_ctrl_c)


@pytest.mark.parametrize("stage", ["make_vec_env", "_start_model", "RatioEvalCallback"])
def test_ctrl_c_during_start_up_writes_nothing(evader_model, tmp_path, capsys, monkeypatch, stage):
    interrupt_after(monkeypatch, stage)
    runs = tmp_path / "runs"
    for resume in ([], ["--resume", str(evader_model)]):
        argv = [
            *TINY, "--total-timesteps", "512", "--runs-dir", str(runs), *resume,
            "--eval-every", "256", "--eval-episodes", "2",
        ]  # fmt: skip
        err = one_line_error(capsys, train_evader.main, argv)
        assert "interrupted during start-up, before training began: nothing was written" in err
    assert not runs.exists()


def test_subprocess_workers_ignore_ctrl_c_from_birth() -> None:
    # Before a worker's first line of its own, or a Ctrl-C to the terminal's process group
    # during its imports prints its traceback: the forkserver that training starts hands its
    # workers Ctrl-C ignored.
    make_vec_env("evader", ["analytic"], GameArgs(), n_envs=1, seed=0, vec_env="subproc").close()
    with multiprocessing.get_context("forkserver").Pool(1) as pool:
        assert pool.apply(signal.getsignal, (signal.SIGINT,)) is signal.SIG_IGN


def forkserver_started(pid: int) -> bool:
    """Whether process `pid` has started multiprocessing's forkserver (SubprocVecEnv's first
    step: the trainer's imports and argument checks are behind it, the workers' ahead)."""
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    for child in children:
        try:
            if b"forkserver" in Path(f"/proc/{child}/cmdline").read_bytes():
                return True
        except OSError:  # it ended meanwhile
            continue
    return False


@pytest.mark.skipif(
    not Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").exists(),
    reason="needs Linux's /proc/<pid>/task/<pid>/children",
)
def test_ctrl_c_to_the_whole_group_during_start_up(tmp_path: Path) -> None:
    # As in a terminal: SIGINT to the trainer and its subprocess workers while they start.
    command = [
        sys.executable, "-m", "training.train_evader", *TINY, "--total-timesteps", "100000",
        "--runs-dir", str(tmp_path / "runs"), "--vec-env", "subproc",
    ]  # fmt: skip
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    proc = subprocess.Popen(
        command, cwd=REPO, env=env, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.monotonic() + 60
    while not forkserver_started(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    # Past the milliseconds in which the trainer ignores Ctrl-C to start the forkserver, into
    # the seconds in which it and the workers import what they need.
    time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert proc.returncode == 2, err
    assert err.startswith("error: interrupted during start-up") and err.count("\n") == 1, err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("module", "argv", "message"),
    [
        (evaluate, ["--bogus", "1"], "error: unrecognized options: --bogus, 1\n"),
        (evaluate, ["--episodes", "x"], "error: --episodes: invalid literal for int()"),
        (evaluate, ["--evader-speed", "0"], "error: game: evader_speed must be a positive number"),
        (evaluate, ["--episodes", "0"], "error: episodes must be a whole number >= 1, got 0\n"),
        (score_cards, ["--first"], "error: missing value for argument '--first'"),
        (train_evader, ["--algorithm", "a2c"], "error: invalid choice 'a2c' for argument"),
        (train_evader, ["--unknown"], "error: unrecognized options: --unknown\n"),
    ],
)
def test_every_argument_error_is_one_error_line(capsys, module, argv, message) -> None:
    # tyro's own errors (unknown options, values it cannot parse or construct) as the tools'.
    assert one_line_error(capsys, module.main, argv).startswith(message)


def test_help_still_goes_to_stdout(capsys) -> None:
    with pytest.raises(SystemExit) as exited:
        evaluate.main(["--help"])
    assert exited.value.code == 0
    captured = capsys.readouterr()
    assert "usage: " in captured.out and "--episodes" in captured.out and captured.err == ""


@pytest.mark.parametrize(
    "module", ["training.train_evader", "training.evaluation.evaluate", "benchmarks.bench_env"]
)
def test_help_into_a_closed_pipe_ends_silently(module: str) -> None:
    # `--help | head -1` where head has already gone: no BrokenPipeError traceback, status 0,
    # as argparse's tools (bench_env here) end.
    reader, writer = os.pipe()
    os.close(reader)
    try:
        done = subprocess.run(
            [sys.executable, "-m", module, "--help"],
            cwd=REPO, stdout=writer, stderr=subprocess.PIPE, text=True, timeout=120,
        )  # fmt: skip
    finally:
        os.close(writer)
    assert (done.returncode, done.stderr) == (0, "")


def test_each_periodic_evaluation_prints_its_line(tmp_path, capsys) -> None:
    argv = [
        *TINY, "--total-timesteps", "512", "--runs-dir", str(tmp_path),
        "--eval-every", "256", "--eval-episodes", "2",
    ]  # fmt: skip
    result = train_evader.main(argv)
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("eval at")]
    with (result.run_dir / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(lines) == len(rows) == 2
    for line, row in zip(lines, rows, strict=True):
        assert line.startswith(
            f"eval at {row['timesteps']} steps: ratio mean {float(row['mean_ratio']):.3f}, "
        ), line


def test_the_benchmark_shows_progress_on_a_terminal() -> None:
    # stderr a terminal, as where a user runs it; stdout (the cards) a pipe.
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # 120 columns
    command = [
        sys.executable,
        "-m",
        "training.evaluation.score_cards",
        "--pursuer",
        "analytic",
        "--first",
        "3",
    ]
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    done = subprocess.run(
        command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=follower, timeout=300
    )
    os.close(follower)
    shown = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # nothing more to read from the closed terminal
            break
        if not chunk:
            break
        shown += chunk
    os.close(leader)
    # The bar of the first suite and opponent, with its count of starts.
    assert done.returncode == 0 and b"default, analytic" in shown and b"/3 [" in shown, shown
    assert b"### analytic (pursuer)" in done.stdout


@pytest.mark.parametrize(
    "script", ["train_evader", "train_pursuer", "self_play", "rllib.self_play"]
)
def test_a_training_script_refuses_bad_arguments_before_loading_torch(script: str) -> None:
    """An argument error is told before SB3, torch and Ray are imported (seconds of start-up)."""
    probe = (
        "import sys, importlib\n"
        f"module = importlib.import_module('training.{script}')\n"
        "try:\n"
        "    module.main(['--evader-speed', '0'])\n"
        "except SystemExit as stop:\n"
        "    print(stop.code, *(m in sys.modules for m in ('torch', 'stable_baselines3', 'ray')))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, check=True
    )
    assert done.stdout.split() == ["2", "False", "False", "False"]
    assert done.stderr.startswith("error: ") and "evader_speed" in done.stderr
