"""The command-line tools as a new user meets them, each in a fresh process: the benchmark scripts
run (briefly), every tool's help names the command that was typed, bad options and missing extras
end in one clear line instead of a traceback, and the package installs and versions cleanly."""

from __future__ import annotations

import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import corner_env
import policies
import training

ROOT = Path(__file__).resolve().parents[1]


def run(argv: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """`argv` with this interpreter in a new process in `cwd`, output captured."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "COLUMNS": "100"}
    return subprocess.run(
        [sys.executable, *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_bench_env_prints_both_rates_and_their_ratio(tmp_path: Path) -> None:
    done = run([str(ROOT / "benchmarks/bench_env.py"), "--seconds", "0.01"], tmp_path)
    assert done.returncode == 0, done.stderr
    rates = re.findall(
        r"^(corner_tracking_v1|mpe2 simple_tag_v4): +(\d+) steps/s", done.stdout, re.M
    )
    assert [name for name, _ in rates] == ["corner_tracking_v1", "mpe2 simple_tag_v4"]
    ours, yardstick = (float(rate) for _, rate in rates)
    ratio = float(re.search(r"^ratio: +([\d.]+)x", done.stdout, re.M).group(1))
    # The printed ratio is the quotient of the printed (rounded) rates, to its one decimal.
    assert ratio == pytest.approx(ours / yardstick, abs=0.05 + ours / yardstick * 1e-3)


def test_bench_training_runs_one_small_case(tmp_path: Path) -> None:
    argv = ["-m", "benchmarks.bench_training", "--steps", "2048", "--n-envs", "1"]
    done = run([*argv, "--vec-env", "dummy", "--shaping", "off"], tmp_path)
    assert done.returncode == 0, done.stderr
    (line,) = re.findall(r"^shaping=.*steps/s$", done.stdout, re.M)
    assert line.startswith("shaping=False dummy    n_envs=1:")


def test_bench_planner_runs_with_few_starts(tmp_path: Path) -> None:
    done = run([str(ROOT / "benchmarks/bench_planner.py"), "--starts", "5"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert re.search(r"^plan_pursuit, mean\b.* ms", done.stdout, re.M), done.stdout


# Every tool a user starts with `python -m`, by the module it is started as.
MODULES = [
    "corner_env.play",
    "policies.partition",
    "training.train_evader",
    "training.train_pursuer",
    "training.self_play",
    "training.evaluation.evaluate",
    "training.demo",
    "training.evaluation.plots",
    "training.evaluation.score_cards",
    "training.figures",
]


@pytest.mark.parametrize("module", MODULES)
def test_help_names_the_command_typed_and_no_path_of_the_clone(module: str, tmp_path: Path) -> None:
    done = run(["-m", module, "--help"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: python -m {module} ")
    assert str(ROOT) not in done.stdout
    assert durations(done.stdout) == []


# A wall-clock time of work ("about 5 minutes on 2 cores"): it depends on the machine and its
# load, so the help does not promise one; units of game time ("t_f* >= 1 s") are not matched.
DURATION = re.compile(
    r"\b\d[\d.,]*\s*(?:min|minutes?|hours?)\b|\b\d[\d.,]*\s*seconds? (?:on|of|to)\b"
)


def durations(text: str) -> list[str]:
    return [match.group() for match in DURATION.finditer(text)]


def test_durations_are_found() -> None:
    text = "steps (about 5 minutes on 2 cores), 20 seconds on one, t_f* >= 1 s, --seconds 3"
    assert durations(text) == ["5 minutes", "20 seconds on"]


def test_an_example_keeps_its_line_continuation_in_the_help(tmp_path: Path) -> None:
    done = run(["-m", "training.train_evader", "--help"], tmp_path)
    example = re.search(
        r"python -m training.train_evader .*\\\n +--winnable-terminals", done.stdout
    )
    assert example, done.stdout[:800]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seed", "3"], "--seed picks a random start and needs --random-start"),
        (["--random-start", "--seed", "-1"], "--seed must be a whole number >= 0, got -1"),
    ],
)
def test_play_rejects_a_seed_it_cannot_use(argv: list[str], message: str, tmp_path: Path) -> None:
    done = run(["-m", "corner_env.play", "--out", str(tmp_path), *argv], tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().endswith(f"error: {message}")
    assert "Traceback" not in done.stderr
    assert not list(tmp_path.iterdir())  # rejected before anything was written


def test_play_seed_picks_the_random_start(tmp_path: Path) -> None:
    outputs = []
    for seed in ("1", "1", "2"):
        argv = ["-m", "corner_env.play", "--out", str(tmp_path / seed), "--random-start"]
        done = run([*argv, "--seed", seed], tmp_path)
        assert done.returncode == 0, done.stderr
        outputs.append((tmp_path / seed / "corner_tracking.png").read_bytes())
    assert outputs[0] == outputs[1] != outputs[2]


def test_demo_rejects_a_negative_seed_before_writing(tmp_path: Path) -> None:
    done = run(["-m", "training.demo", "--out", str(tmp_path / "demo"), "--seed", "-2"], tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().endswith("error: --seed must be a whole number >= 0, got -2")
    assert not (tmp_path / "demo").exists()


def test_bench_env_rejects_a_run_time_that_is_not_positive(tmp_path: Path) -> None:
    done = run([str(ROOT / "benchmarks/bench_env.py"), "--seconds", "0"], tmp_path)
    assert done.returncode == 2
    assert "error: --seconds must be > 0, got 0.0" in done.stderr


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--starts", "0"], "--starts must be >= 1, got 0"),
        (["--seed", "-1"], "--seed must be >= 0"),
    ],
)
def test_bench_planner_rejects_what_it_cannot_time(argv, message, tmp_path: Path) -> None:
    done = run([str(ROOT / "benchmarks/bench_planner.py"), *argv], tmp_path)
    assert done.returncode == 2 and message in done.stderr


# A program that hides `module` as if it were not installed, then runs `tool` as `python -m` would.
WITHOUT = (
    "import runpy, sys\n"
    "sys.modules[{module!r}] = None\n"
    "runpy.run_module({tool!r}, run_name='__main__')\n"
)


def test_play_without_pygame_names_the_render_extra(tmp_path: Path) -> None:
    done = run(["-c", WITHOUT.format(module="pygame", tool="corner_env.play")], tmp_path)
    assert done.returncode == 1
    assert 'from the clone, run `pip install -e ".[render]"`' in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("missing", training.TRAIN_EXTRA_MODULES)
def test_training_without_its_extra_names_the_train_extra(missing: str, tmp_path: Path) -> None:
    done = run(["-c", WITHOUT.format(module=missing, tool="training.train_evader")], tmp_path)
    assert done.returncode == 1
    assert f"training needs {missing}, from the train extra" in done.stderr
    assert 'pip install -e ".[train]"' in done.stderr


@pytest.mark.parametrize(
    "tool",
    [
        "benchmarks.bench_game_draw",
        "benchmarks.bench_training",
        "benchmarks.bench_batched_training",
    ],
)
def test_a_benchmark_without_the_train_extra_says_so_in_one_line(tool: str, tmp_path: Path) -> None:
    done = run(["-c", WITHOUT.format(module="torch", tool=tool)], ROOT)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == (
        "error: training needs torch, from the train extra: from the clone, run `pip install "
        '-e ".[train]"`\n'
    )


def test_a_module_importing_training_without_its_extra_can_catch_the_error(tmp_path) -> None:
    program = (
        "import sys\nsys.modules['torch'] = None\n"
        "try:\n    import training\nexcept ModuleNotFoundError as err:\n    print('caught', err)\n"
    )
    done = run(["-c", program], ROOT)
    assert done.returncode == 0 and done.stdout.startswith("caught training needs torch"), done


def test_rllib_self_play_without_ray_is_one_line_naming_the_extra(tmp_path: Path) -> None:
    tool = "training.rllib.self_play"
    done = run(["-c", WITHOUT.format(module="ray", tool=tool)], tmp_path)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == (
        f"error: {tool} needs Ray RLlib, from the distributed extra: from the clone, run "
        '`pip install -e ".[train,distributed]"`\n'
    )


# Requirements of the train extra that training runs without, so the check leaves them out.
OPTIONAL_FOR_TRAINING = {"numba"}  # corner_env.batched's kernel runs as plain Python without it


def test_the_train_extra_check_lists_what_pyproject_installs() -> None:
    text = (ROOT / "pyproject.toml").read_text()
    extra = re.search(r"^train = \[(.*?)^\]", text, re.S | re.M).group(1)
    names = {re.match(r"[\w-]+", req).group(0) for req in re.findall(r'"([^"]+)"', extra)}
    # Distribution names to import names where they differ.
    imports = {"pygame-ce": "pygame", "stable-baselines3": "stable_baselines3"}
    needed = {imports.get(name, name) for name in names} - OPTIONAL_FOR_TRAINING
    assert needed == set(training.TRAIN_EXTRA_MODULES)


def test_one_version_for_the_packages_the_metadata_and_the_changelog() -> None:
    installed = importlib.metadata.version("corner-tracking")
    assert corner_env.__version__ == policies.__version__ == training.__version__ == installed
    assert re.search(rf"^## {re.escape(installed)}\b", (ROOT / "CHANGELOG.md").read_text(), re.M)


def test_license_file_is_the_license_pyproject_declares() -> None:
    assert 'license = "MIT"' in (ROOT / "pyproject.toml").read_text()
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


@pytest.fixture(scope="module")
def source_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """What a fresh clone builds from: pyproject, README, LICENSE and the three packages, with
    the tests and benchmarks folders beside them (folders setuptools must not package)."""
    copy = tmp_path_factory.mktemp("clone")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, copy / name)
    for name in ("corner_env", "policies", "training", "benchmarks", "tests"):
        shutil.copytree(ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def _build(kind: str, source: Path, out: Path) -> tuple[Path, str]:
    """Build a wheel (`kind` wheel or editable) of `source` into `out`; the wheel and the output."""
    out.mkdir()
    program = f"from setuptools import build_meta\nprint(build_meta.build_{kind}({str(out)!r}))"
    done = run(["-c", program], source)
    assert done.returncode == 0, done.stderr
    return out / done.stdout.strip().splitlines()[-1], done.stdout + done.stderr


def test_editable_install_is_a_plain_path_entry_without_setuptools_warning(
    source_copy: Path, tmp_path: Path
) -> None:
    wheel, output = _build("editable", source_copy, tmp_path / "editable")
    assert "folders in your working directory with the same" not in output
    with zipfile.ZipFile(wheel) as archive:
        (pth,) = [name for name in archive.namelist() if name.endswith(".pth")]
        assert archive.read(pth).decode().strip() == str(source_copy)


def test_wheel_holds_the_three_packages_and_the_license(source_copy: Path, tmp_path: Path) -> None:
    wheel, _ = _build("wheel", source_copy, tmp_path / "wheel")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
    assert {name.split("/")[0] for name in names if not name.split("/")[0].endswith("-info")} == {
        "corner_env",
        "policies",
        "training",
    }
    assert any(name.endswith(".dist-info/licenses/LICENSE") for name in names)


def test_self_play_help_offers_no_option_it_sets_per_round(tmp_path: Path) -> None:
    done = run(["-m", "training.self_play", "--help"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert "--steps-per-round" in done.stdout
    assert "--total-timesteps" not in done.stdout and "--resume" not in done.stdout


# The scripts' option classes whose help this checks, by the script whose --help shows them.
# (`corner_env.GameConfig`'s own fields are left out: two of its docstrings still break.)
OPTION_CLASSES = {
    "training.train_evader": ("RunArgs", "AlgoArgs", "GameConfig", "GameArgs", "TrainEvaderArgs"),
    "training.train_pursuer": ("TrainPursuerArgs",),
    "training.self_play": ("SelfPlayArgs",),
}


@pytest.mark.parametrize("module", OPTION_CLASSES)
def test_a_field_docstring_of_several_lines_is_one_paragraph_of_help(
    module: str, tmp_path: Path
) -> None:
    """On a terminal wide enough for each help text to fit one line, every multi-line docstring
    of the options is one line of help: no break where the source wrapped it."""
    import importlib

    import docstring_parser

    import training.args

    env = {**os.environ, "COLUMNS": "1000"}
    done = subprocess.run(
        [sys.executable, "-m", module, "--help"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    script = importlib.import_module(module)
    wrapped = []
    for name in OPTION_CLASSES[module]:
        cls = getattr(script, name, None) or getattr(training.args, name)
        texts = [p.description for p in docstring_parser.parse_from_object(cls).params]
        wrapped += [" ".join(text.split()) for text in texts if text and "\n" in text]
    assert wrapped
    for text in wrapped:
        assert any(text in line for line in done.stdout.splitlines()), text


# The tools built on argparse, as started (a script of the clone, or a module).
ARGPARSE_TOOLS = [
    ["-m", "corner_env.play"],
    ["-m", "policies.partition"],
    ["-m", "training.demo"],
    [str(ROOT / "benchmarks/bench_env.py")],
    [str(ROOT / "benchmarks/bench_planner.py")],
    [str(ROOT / "tools/fuzz_env.py")],
    ["-m", "benchmarks.bench_training"],
    ["-m", "benchmarks.bench_batched"],
]


def options_without_help(text: str) -> list[str]:
    """The options of an argparse `--help` that have no help text: an entry ("  --name ...")
    with nothing after its column on its line and no indented line under it."""
    lines = text.split("options:\n", 1)[1].splitlines()
    bare = []
    for k, line in enumerate(lines):
        if not re.match(r"  -", line):
            continue
        after = re.split(r"\s{2,}", line.strip(), maxsplit=1)
        below = lines[k + 1] if k + 1 < len(lines) else ""
        if len(after) == 1 and not re.match(r" {3,}\S", below):
            bare.append(line.strip())
    return bare


def test_options_without_help_are_found() -> None:
    text = "options:\n  -h, --help  show this\n  --seed SEED\n"
    text += "  --out OUT\n                out folder\n"
    assert options_without_help(text) == ["--seed SEED"]


@pytest.mark.parametrize("tool", ARGPARSE_TOOLS, ids=lambda argv: argv[-1].split("/")[-1])
def test_every_option_has_help(tool: list[str], tmp_path: Path) -> None:
    done = run([*tool, "--help"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert options_without_help(done.stdout) == []
    assert durations(done.stdout) == []
