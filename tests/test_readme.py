"""The README's code blocks, registry forms and commands run as written, each in a fresh
interpreter (as a new user's would), and print what the README says they print.

Conventions the README keeps so that this test can read it: ```python blocks are programs (or
doctests, if they start with `>>>`), ```sh blocks are commands, and a ```text block right after
a code block, with one line of prose between them, is what that block prints. Commands run at
small sizes: the step and episode counts are cut (`small`), nothing else of the command changes.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from training.args import AlgoArgs, RunArgs

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", flags=re.S | re.M)
BLOCKS = [(m.group(1), m.group(2), m.start(), m.end()) for m in FENCE.finditer(README)]


def _expected_output(index: int) -> str | None:
    """The ```text block printed by block `index`, if the README gives one."""
    if index + 1 >= len(BLOCKS):
        return None
    lang, body, start, _ = BLOCKS[index + 1]
    between = README[BLOCKS[index][3] : start].strip()
    return body if lang == "text" and between and "\n\n" not in between else None


PYTHON = [i for i, block in enumerate(BLOCKS) if block[0] == "python"]
SHELL = [i for i, block in enumerate(BLOCKS) if block[0] == "sh"]

# Lines of ```sh blocks this test does not run, and why.
NOT_RUN = {
    "make ": "make test is this suite; tests/test_training.py runs the demo at a small size",
    "pip install": "changes the environment; `make` installs from a fresh clone",
}
# Options that set how long a command runs. Step counts are scaled (see `small`); the others
# take a small value.
STEP_OPTIONS = ("--total-timesteps", "--eval-every", "--steps-per-round")
SMALL_EPISODES = "2"
SMALL_VALUES = {
    "--seconds": "0.01",
    "--episodes": SMALL_EPISODES,
    "--eval-episodes": SMALL_EPISODES,
    "--final-episodes": SMALL_EPISODES,
    "--first": SMALL_EPISODES,
    "--imitation-episodes": "2",
    "--imitation-rounds": "1",
    "--imitation-epochs": "2",
}
# Options a command is given where it leaves a long default, by the script or module it runs:
# self_play evaluates each round's models and each training on 50 and 30 starts, the training
# scripts run 200k steps, the benchmarks time for seconds or over hundreds of starts.
ROLLOUT = AlgoArgs().n_steps * RunArgs().n_envs  # steps of one PPO rollout with the defaults
TRAINING = {"--total-timesteps": str(ROLLOUT), "--eval-episodes": SMALL_EPISODES}
SMALL_EXTRAS = {
    "training.train_evader": TRAINING,
    "training.train_pursuer": TRAINING,
    "training.self_play": {"--final-episodes": SMALL_EPISODES, "--eval-episodes": SMALL_EPISODES},
    "training.evaluation.score_cards": {"--first": SMALL_EPISODES},
    "benchmarks/bench_env.py": {"--seconds": "0.01"},
    "benchmarks/bench_planner.py": {"--starts": "5"},
    "benchmarks/fuzz_env.py": {"--seconds": "0.01"},
    "benchmarks.bench_batched": {"--seconds": "0.01", "--sizes": "1", "--ppo-steps": "0"},
    "benchmarks.bench_batched_training": {
        "--steps": "1",
        "--rounds": "1",
        "--sizes": "2",
        "--env-seconds": "0.01",
    },
    "policies.partition": {"--size": "20", "--word-size": "6"},
}


def _env() -> dict[str, str]:
    return {**os.environ, "SDL_VIDEODRIVER": "dummy", "COLUMNS": "100"}


def run_fresh(argv: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """`argv` in a new process in `cwd`; fails the test, with its output, unless it succeeds."""
    done = subprocess.run(
        argv, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout, check=False
    )
    shown = "python -c <a README block>" if argv[1] == "-c" else shlex.join(argv)
    assert done.returncode == 0, f"{shown} failed:\n{done.stdout}\n{done.stderr}"
    return done


def small(command: str) -> list[str]:
    """`command` (one README line) as argv at small sizes: every step count made one default PPO
    rollout per million steps, rounded up (so that a resumed run still has more steps to go than
    its checkpoint), the options of SMALL_VALUES set to theirs, and those of SMALL_EXTRAS that the
    command leaves out added."""
    argv = shlex.split(command)
    assert argv[0] == "python", f"README command {command!r} does not start with python"
    argv[0] = sys.executable
    for k, word in enumerate(argv[:-1]):
        if word in STEP_OPTIONS:
            argv[k + 1] = str(ROLLOUT * math.ceil(int(argv[k + 1]) / 1_000_000))
        elif word in SMALL_VALUES:
            argv[k + 1] = SMALL_VALUES[word]
    module = argv[2] if argv[1] == "-m" else argv[1]
    for option, value in SMALL_EXTRAS.get(module, {}).items():
        if option not in argv:
            argv += [option, value]
    return argv


def shell_commands(body: str) -> list[str]:
    """The commands of a ```sh block: continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", body)
    return [line.split("  #")[0].strip() for line in joined.splitlines() if line.strip()]


def with_run_folders(command: str, cwd: Path) -> str:
    """`command` with each `runs/<name>__<seed>__<stamp>/...` placeholder replaced by the latest
    run folder of that name that an earlier command of its block made."""

    def folder(match: re.Match) -> str:
        found = sorted(cwd.glob(match.group(1) + "*"))
        assert found, f"no earlier command made {match.group(0)}"
        return str(found[-1].relative_to(cwd))

    return re.sub(r"(runs/[\w.-]+__\d+__)<stamp>", folder, command)


@pytest.mark.parametrize("index", PYTHON)
def test_python_block_runs_and_prints_what_the_readme_says(index: int, tmp_path: Path) -> None:
    body = BLOCKS[index][1]
    if body.lstrip().startswith(">>>"):
        runner = (
            "import doctest, sys\n"
            "test = doctest.DocTestParser().get_doctest(sys.argv[1], {}, 'README', None, 0)\n"
            "runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)\n"
            "runner.run(test)\n"
            "sys.exit(min(runner.failures, 1))\n"
        )
        run_fresh([sys.executable, "-c", runner, body], tmp_path)
        return
    printed = run_fresh([sys.executable, "-c", body], tmp_path).stdout
    expected = _expected_output(index)
    if expected is not None:
        assert printed == expected


def test_readme_has_blocks_of_each_kind_and_stated_outputs() -> None:
    assert len(PYTHON) >= 3 and len(SHELL) >= 3
    assert sum(_expected_output(i) is not None for i in PYTHON + SHELL) >= 3
    # A block of another language would be neither run nor compared.
    assert {lang for lang, *_ in BLOCKS} <= {"python", "sh", "text", "bibtex"}


@pytest.mark.slow
@pytest.mark.parametrize("index", SHELL)
def test_shell_block_runs_at_small_sizes(index: int, tmp_path: Path) -> None:
    commands = shell_commands(BLOCKS[index][1])
    skipped = [c for c in commands if any(c.startswith(prefix) for prefix in NOT_RUN)]
    # The commands run where a reader runs them, beside the shipped models.
    (tmp_path / "models").symlink_to(REPO / "models")
    printed = ""
    for command in commands:
        if command not in skipped:
            printed += run_fresh(small(with_run_folders(command, tmp_path)), tmp_path).stdout
    if len(skipped) == len(commands):
        pytest.skip("; ".join(NOT_RUN[p] for p in NOT_RUN if any(c.startswith(p) for c in skipped)))
    expected = _expected_output(index)
    if expected is not None:
        assert printed == expected


def test_small_sizes_cut_counts_and_keep_resumes_ahead_of_their_checkpoint() -> None:
    argv = small("python -m training.train_evader --total-timesteps 2000000 --eval-episodes 60")
    assert argv[3:] == ["--total-timesteps", str(2 * ROLLOUT), "--eval-episodes", "2"]
    # A resume to 3 M steps goes past the 2 M-step run it continues.
    assert small("python x.py --total-timesteps 3000000")[-1] == str(3 * ROLLOUT)
    assert small("python -m training.self_play --steps-per-round 150000")[3:] == [
        *("--steps-per-round", str(ROLLOUT)),
        *("--final-episodes", "2", "--eval-episodes", "2"),
    ]
    # A long run time is cut; a training command without a step count gets a small one.
    assert small("python benchmarks/fuzz_env.py --seconds 3600")[2:] == ["--seconds", "0.01"]
    assert small("python -m training.train_pursuer --n-envs 8")[3:] == [
        *("--n-envs", "8", "--total-timesteps", str(ROLLOUT), "--eval-episodes", "2"),
    ]


# The registry forms of the README's table (its rows start with "|"), exactly as it writes them.
TABLE = "\n".join(line for line in README.splitlines() if line.startswith("|"))
MAKE_FORMS = re.findall(r"`((?:pettingzoo|gymnasium)\.make\([^`]*\))`", TABLE)


@pytest.mark.parametrize("form", MAKE_FORMS)
def test_registry_form_works_in_a_fresh_interpreter(form: str, tmp_path: Path) -> None:
    if form.startswith("pettingzoo"):
        # The README asks for `import corner_env` first, on the same table row.
        (row,) = [line for line in TABLE.splitlines() if form in line]
        assert f"after `import corner_env`, `{form}`" in row
        program = f"import corner_env\nimport pettingzoo\nenv = {form}\n"
        kind = "AECEnv" if '"aec"' in form else "ParallelEnv"
        program += f"assert isinstance(env, pettingzoo.{kind}), type(env)\nenv.reset(seed=0)\n"
    else:
        # Nothing but gymnasium imported: the id's module prefix must bring the game in.
        program = f"import gymnasium\nenv = {form}\nobservation, info = env.reset(seed=0)\n"
        program += "assert env.observation_space.contains(observation)\n"
    run_fresh([sys.executable, "-c", program], tmp_path)


def test_the_table_gives_every_registered_form() -> None:
    assert len(MAKE_FORMS) == 4
    assert sum(f.startswith("gymnasium") for f in MAKE_FORMS) == 2


# Commands the README's prose names (not in a block), run at small sizes as `small` makes them.
INLINE_COMMANDS = re.findall(r"`(python [^`]*)`", README)


@pytest.mark.parametrize("command", INLINE_COMMANDS)
def test_command_in_the_prose_runs_at_small_size(command: str, tmp_path: Path) -> None:
    argv = small(command)
    module = argv[2] if argv[1] == "-m" else argv[1]
    if module.startswith("benchmarks/"):  # a script of the clone, not an installed module
        argv[1] = str(Path(__file__).resolve().parents[1] / module)
    run_fresh(argv, tmp_path)
