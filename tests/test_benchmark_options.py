"""The benchmark scripts and the fuzzer refuse numbers out of range, and a missing yardstick, with
one `error:` line and exit status 2 before any work; each runs at a small size.

Each case calls the script's real `main(argv)` in this process (no wall clock is read: a refusal
comes before any measure, the small run's rates are only checked for their form).
"""

from __future__ import annotations

import importlib
import re
import sys

import pytest

REFUSED = [
    ("benchmarks.bench_env", ["--seconds", "0"], "--seconds must be > 0, got 0.0"),
    ("benchmarks.bench_env", ["--seconds", "inf"], "--seconds must be a finite number > 0"),
    ("benchmarks.bench_batched", ["--seconds", "nan"], "--seconds must be > 0, got nan"),
    ("benchmarks.bench_batched", ["--sizes", "4", "0"], "--sizes must be whole numbers >= 1"),
    ("benchmarks.bench_batched", ["--ppo-steps", "-1"], "--ppo-steps must be a whole number >= 0"),
    ("benchmarks.bench_batched_training", ["--steps", "0"], "--steps must be a whole number >= 1"),
    ("benchmarks.bench_batched_training", ["--rounds", "0"], "--rounds must be a whole number >="),
    ("benchmarks.bench_batched_training", ["--sizes", "0"], "--sizes must be whole numbers >= 1"),
    (
        "benchmarks.bench_batched_training",
        ["--env-seconds", "-1"],
        "--env-seconds must be a finite number >= 0, got -1.0",
    ),
    ("benchmarks.bench_game_draw", ["--steps", "-1"], "--steps must be a whole number >= 1, got -"),
    ("benchmarks.bench_game_draw", ["--rounds", "0"], "--rounds must be a whole number >= 1, got"),
    ("benchmarks.bench_planner", ["--starts", "0"], "--starts must be >= 1, got 0"),
    ("benchmarks.bench_planner", ["--seed", "-1"], "--seed must be >= 0, got -1"),
    ("benchmarks.bench_training", ["--steps", "100"], "--steps must be a whole number >= 2048"),
    ("benchmarks.bench_training", ["--n-envs", "0"], "--n-envs must be whole numbers >= 1"),
    ("tools.fuzz_env", ["--seconds", "0"], "--seconds must be > 0, got 0.0"),
    ("tools.fuzz_env", ["--report-every", "-2"], "--report-every must be > 0, got -2.0"),
    ("tools.fuzz_env", ["--seed", "-1"], "--seed must be a whole number >= 0, got -1"),
    ("tools.fuzz_env", ["--total-timesteps", "0"], "--total-timesteps must be a whole number >= 1"),
    ("tools.fuzz_env", ["--show", "-1"], "--show must be a whole number >= 0, got -1"),
]


def refusal(module: str, argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[str, str]:
    """What `module.main(argv)` printed (stdout, stderr) before it exited with status 2."""
    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as exited:
        main(argv)
    assert exited.value.code == 2
    return capsys.readouterr()


@pytest.mark.parametrize(("module", "argv", "message"), REFUSED, ids=lambda x: str(x))
def test_a_number_out_of_range_is_refused_naming_the_option_and_its_range(
    module: str, argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out, err = refusal(module, argv, capsys)
    assert out == ""
    assert re.search(r"error: (.*)$", err.strip()).group(1).startswith(message), err


@pytest.mark.parametrize(
    ("module", "argv", "script"),
    [
        ("benchmarks.bench_env", ["--seconds", "0.01"], "benchmarks/bench_env.py"),
        (
            "benchmarks.bench_batched",
            ["--seconds", "0.01", "--sizes", "1", "--ppo-steps", "0"],
            "benchmarks.bench_batched",
        ),
    ],
)
def test_without_mpe2_one_line_names_the_extra_before_any_work(
    module: str,
    argv: list[str],
    script: str,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "mpe2", None)  # as if not installed
    out, err = refusal(module, argv, capsys)
    assert out == ""
    assert err == f'error: {script} needs mpe2, its yardstick: pip install -e ".[dev]"\n'


def test_bench_game_draw_runs_at_a_small_size(capsys: pytest.CaptureFixture[str]) -> None:
    from benchmarks import bench_game_draw

    bench_game_draw.main(["--steps", "1", "--rounds", "1", "--shaping", "off"])
    (line,) = capsys.readouterr().out.splitlines()
    assert re.fullmatch(
        r"value shaping off: one game [\d,]+ steps per CPU second, drawn games [\d,]+ "
        r"\(x [\d.]+; best of 1\)",
        line,
    ), line
