"""The pages a reader uses, README.md and every page of docs/, work as written: their code
blocks, registry forms and commands run, each in a fresh interpreter (as a new user's would),
and print what the page says they print; their links and images lead to files; and the site
builds.

Conventions the pages keep so that this test can read them: ```python blocks are programs (or
doctests, if they start with `>>>`), ```sh blocks are commands, and a ```text block right after
a code block, with one line of prose between them, is what that block prints. Commands run at
small sizes: each module a page runs has its small options in SIZES (a command of a module
without them fails), the step and episode counts are cut, and nothing else of the command
changes.
"""

from __future__ import annotations

import importlib.util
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
DOCS = REPO / "docs"
PAGES = [REPO / "README.md", *sorted(DOCS.glob("*.md"))]
TEXT = {page: page.read_text() for page in PAGES}
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", flags=re.S | re.M)
BLOCKS = {
    page: [(m.group(1), m.group(2), m.start(), m.end()) for m in FENCE.finditer(text)]
    for page, text in TEXT.items()
}


def _name(page: Path) -> str:
    return str(page.relative_to(REPO))


def _expected_output(page: Path, index: int) -> str | None:
    """The ```text block printed by block `index` of `page`, if the page gives one."""
    blocks = BLOCKS[page]
    if index + 1 >= len(blocks):
        return None
    lang, body, start, _ = blocks[index + 1]
    between = TEXT[page][blocks[index][3] : start].strip()
    return body if lang == "text" and between and "\n\n" not in between else None


def _of_kind(lang: str) -> list:
    return [
        pytest.param(page, i, id=f"{_name(page)}:{i}")
        for page, blocks in BLOCKS.items()
        for i, block in enumerate(blocks)
        if block[0] == lang
    ]


PYTHON = _of_kind("python")
SHELL = _of_kind("sh")

# Lines of ```sh blocks this test does not run, and why.
NOT_RUN = {
    "make ": "make test is this suite; tests/test_training.py runs the demo at a small size",
    "pip install": "changes the environment; `make` installs from a fresh clone",
    "python -m pytest": "runs tests, which this suite does itself",
}
# Options that set how many steps a command trains for: scaled (see `small`) where a page gives
# them, set to one PPO rollout where it leaves them out.
STEP_OPTIONS = ("--total-timesteps", "--eval-every", "--steps-per-round")
SMALL_EPISODES = "2"
# Options that set how long a command runs, made small in every command that gives them.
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
ROLLOUT = AlgoArgs().n_steps * RunArgs().n_envs  # steps of one PPO rollout with the defaults
TRAINING = {"--total-timesteps": str(ROLLOUT), "--eval-episodes": SMALL_EPISODES}
# Every script or module a page runs, with the options that make it small, whether the page
# gives them (their value is replaced) or not (they are added). A module that is quick at its
# defaults has none. The training scripts run 200k steps by default, self-play evaluates each
# round's models on 50 and 30 starts, the benchmarks time for seconds or over hundreds of starts.
SIZES: dict[str, dict[str, str]] = {
    "training.train_evader": TRAINING,
    "training.train_pursuer": TRAINING,
    "training.self_play": {
        "--steps-per-round": str(ROLLOUT),
        "--final-episodes": SMALL_EPISODES,
        "--eval-episodes": SMALL_EPISODES,
    },
    "training.rllib.self_play": {"--total-timesteps": str(ROLLOUT)},
    "training.evaluation.evaluate": {"--episodes": SMALL_EPISODES},
    "training.evaluation.score_cards": {"--first": SMALL_EPISODES},
    "benchmarks/bench_env.py": {"--seconds": "0.01"},
    "benchmarks/bench_planner.py": {"--starts": "5"},
    "tools/fuzz_env.py": {"--seconds": "0.01"},
    "benchmarks.bench_batched": {"--seconds": "0.01", "--sizes": "1", "--ppo-steps": "0"},
    "benchmarks.bench_batched_training": {
        "--steps": "1",
        "--rounds": "1",
        "--sizes": "2",
        "--env-seconds": "0.01",
    },
    "benchmarks.bench_game_draw": {"--steps": "64", "--rounds": "1", "--shaping": "off"},
    "policies.partition": {"--size": "20", "--word-size": "6"},
    "corner_env.play": {},  # one episode
    "pydoc": {},  # prints a docstring
}


def _env() -> dict[str, str]:
    return {**os.environ, "SDL_VIDEODRIVER": "dummy", "COLUMNS": "100", "NO_MKDOCS_2_WARNING": "1"}


def run_fresh(argv: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    """`argv` in a new process in `cwd`; fails the test, with its output, unless it succeeds."""
    done = subprocess.run(
        argv, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout, check=False
    )
    shown = "python -c <a page's block>" if argv[1] == "-c" else shlex.join(argv)
    assert done.returncode == 0, f"{shown} failed:\n{done.stdout}\n{done.stderr}"
    return done


def _set_option(argv: list[str], option: str, value: str) -> list[str]:
    """`argv` with `option` given `value` alone: its values there (all up to the next option)
    replaced, or the option added at the end."""
    if option not in argv:
        return [*argv, option, value]
    k = argv.index(option) + 1
    end = k
    while end < len(argv) and not argv[end].startswith("--"):
        end += 1
    return [*argv[:k], value, *argv[end:]]


def small(command: str) -> list[str]:
    """`command` (one line of a page) as argv at small sizes: every step count made one default
    PPO rollout per million steps, rounded up (so that a resumed run still has more steps to go
    than its checkpoint), the options of SMALL_VALUES set to theirs, and the module's SIZES set
    (step counts it leaves out added). A script of the clone runs from the clone."""
    argv = shlex.split(command)
    assert argv[0] == "python", f"command {command!r} does not start with python"
    argv[0] = sys.executable
    module = argv[2] if argv[1] == "-m" else argv[1]
    assert module in SIZES, f"{command!r}: give {module} its small options in SIZES"
    for k, word in enumerate(argv[:-1]):
        if word in STEP_OPTIONS:
            argv[k + 1] = str(ROLLOUT * math.ceil(int(argv[k + 1]) / 1_000_000))
        elif word in SMALL_VALUES:
            argv[k + 1] = SMALL_VALUES[word]
    for option, value in SIZES[module].items():
        if option not in STEP_OPTIONS or option not in argv:
            argv = _set_option(argv, option, value)
    if module.startswith(("benchmarks/", "tools/")):  # a script of the clone, not installed
        argv[1] = str(REPO / module)
    return argv


def shell_commands(body: str) -> list[str]:
    """The commands of a ```sh block: continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", body)
    return [line.split("  #")[0].strip() for line in joined.splitlines() if line.strip()]


def _not_run(command: str) -> str | None:
    """Why this test does not run `command`, or None if it does."""
    return next((why for prefix, why in NOT_RUN.items() if command.startswith(prefix)), None)


def with_run_folders(command: str, cwd: Path) -> str:
    """`command` with each `runs/<name>__<seed>__<stamp>/...` placeholder replaced by the latest
    run folder of that name that an earlier command of its block made."""

    def folder(match: re.Match) -> str:
        found = sorted(cwd.glob(match.group(1) + "*"))
        assert found, f"no earlier command made {match.group(0)}"
        return str(found[-1].relative_to(cwd))

    return re.sub(r"(runs/[\w.-]+__\d+__)<stamp>", folder, command)


def _prose(text: str) -> str:
    """`text` without its fenced blocks (whose lines are code, not prose)."""
    return FENCE.sub("", text)


# Commands the pages' prose names (not in a block), each once, run at small sizes.
INLINE_COMMANDS = sorted(
    {
        " ".join(command.split())
        for text in TEXT.values()
        for command in re.findall(r"`(python [^`\s][^`]*)`", _prose(text))
    }
)
BLOCK_COMMANDS = sorted(
    {
        command
        for page, blocks in BLOCKS.items()
        for lang, body, *_ in blocks
        if lang == "sh"
        for command in shell_commands(body)
        if _not_run(command) is None
    }
)


@pytest.mark.parametrize("page, index", PYTHON)
def test_python_block_runs_and_prints_what_the_page_says(
    page: Path, index: int, tmp_path: Path
) -> None:
    body = BLOCKS[page][index][1]
    if body.lstrip().startswith(">>>"):
        runner = (
            "import doctest, sys\n"
            "test = doctest.DocTestParser().get_doctest(sys.argv[1], {}, 'page', None, 0)\n"
            "runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)\n"
            "runner.run(test)\n"
            "sys.exit(min(runner.failures, 1))\n"
        )
        run_fresh([sys.executable, "-c", runner, body], tmp_path)
        return
    printed = run_fresh([sys.executable, "-c", body], tmp_path).stdout
    expected = _expected_output(page, index)
    if expected is not None:
        assert printed == expected


def test_a_block_that_trains_sets_torch_to_one_thread_first() -> None:
    """torch's threads fight the env for the cores (on two, SB3 ran many times slower), so
    every example that trains sets one thread before it loads stable-baselines3."""
    trains = [
        (page, body)
        for page, blocks in BLOCKS.items()
        for lang, body, *_ in blocks
        if lang == "python" and ".learn(" in body
    ]
    assert trains
    for page, body in trains:
        threads = body.find("torch.set_num_threads(1)")
        assert 0 <= threads < body.find("stable_baselines3"), _name(page)


def test_the_layout_table_names_files_that_exist() -> None:
    """contributing.md's table of where things go: every file a package's row names is in it."""
    rows = re.findall(r"^\| `([\w/]+)/` \| (.*) \|$", TEXT[DOCS / "contributing.md"], flags=re.M)
    assert {package for package, _ in rows} >= {"corner_env", "policies", "training", "tools"}
    for package, holds in rows:
        files = {path.name for path in (REPO / package).rglob("*")}
        named = re.findall(r"`(\w+\.(?:py|json)|\w+/)`", holds)
        assert [name for name in named if name.rstrip("/") not in files] == [], package


def test_pages_have_blocks_of_each_kind_and_stated_outputs() -> None:
    assert len(PYTHON) >= 3 and len(SHELL) >= 3
    stated = [p for p in PYTHON + SHELL if _expected_output(*p.values) is not None]
    assert len(stated) >= 3
    # A block of another language would be neither run nor compared.
    assert {lang for blocks in BLOCKS.values() for lang, *_ in blocks} <= {
        "python",
        "sh",
        "text",
        "bibtex",
    }


@pytest.mark.slow
@pytest.mark.parametrize("page, index", SHELL)
def test_shell_block_runs_at_small_sizes(page: Path, index: int, tmp_path: Path) -> None:
    commands = shell_commands(BLOCKS[page][index][1])
    reasons = {why for command in commands if (why := _not_run(command)) is not None}
    # The commands run where a reader runs them, beside the shipped models.
    (tmp_path / "models").symlink_to(REPO / "models")
    printed = ""
    for command in commands:
        if _not_run(command) is None:
            printed += run_fresh(small(with_run_folders(command, tmp_path)), tmp_path).stdout
    if all(_not_run(command) is not None for command in commands):
        pytest.skip("; ".join(sorted(reasons)))
    expected = _expected_output(page, index)
    if expected is not None:
        assert printed == expected


@pytest.mark.parametrize("command", BLOCK_COMMANDS + INLINE_COMMANDS)
def test_every_command_a_page_runs_has_small_sizes(command: str) -> None:
    argv = small(command.replace("<stamp>", "0"))
    module = argv[2] if argv[1] == "-m" else Path(argv[1]).relative_to(REPO).as_posix()
    for option, value in SIZES[module].items():
        given = argv[argv.index(option) + 1]
        if option in STEP_OPTIONS:
            assert int(given) <= ROLLOUT * 10, (command, option)
        else:
            assert given == value, (command, option)
    for option, value in SMALL_VALUES.items():
        if option in argv:
            assert argv[argv.index(option) + 1] == value, (command, option)


def test_small_sizes_cut_counts_and_keep_resumes_ahead_of_their_checkpoint() -> None:
    argv = small("python -m training.train_evader --total-timesteps 2000000 --eval-episodes 60")
    assert argv[3:] == ["--total-timesteps", str(2 * ROLLOUT), "--eval-episodes", "2"]
    # A resume to 3 M steps goes past the 2 M-step run it continues.
    assert small("python -m training.train_pursuer --total-timesteps 3000000")[4] == str(
        3 * ROLLOUT
    )
    assert small("python -m training.self_play --steps-per-round 150000")[3:] == [
        *("--steps-per-round", str(ROLLOUT)),
        *("--final-episodes", "2", "--eval-episodes", "2"),
    ]
    # A long run time is cut, a script of the clone runs from the clone; a training command
    # without a step count gets a small one.
    assert small("python tools/fuzz_env.py --seconds 3600")[1:] == [
        str(REPO / "tools/fuzz_env.py"),
        *("--seconds", "0.01"),
    ]
    assert small("python -m training.train_pursuer --n-envs 8")[3:] == [
        *("--n-envs", "8", "--total-timesteps", str(ROLLOUT), "--eval-episodes", "2"),
    ]
    # A size the page gives is replaced, all its values, and one it leaves out is added.
    assert small("python -m benchmarks.bench_game_draw --steps 20000 --shaping off on")[3:] == [
        *("--steps", "64", "--shaping", "off", "--rounds", "1"),
    ]
    with pytest.raises(AssertionError, match=r"give benchmarks\.no_such_module its small options"):
        small("python -m benchmarks.no_such_module")


# The registry forms of the pages' tables (their rows start with "|"), exactly as they write them.
TABLE = "\n".join(
    line for text in TEXT.values() for line in text.splitlines() if line.startswith("|")
)
MAKE_FORMS = sorted(set(re.findall(r"`((?:pettingzoo|gymnasium)\.make\([^`]*\))`", TABLE)))


@pytest.mark.parametrize("form", MAKE_FORMS)
def test_registry_form_works_in_a_fresh_interpreter(form: str, tmp_path: Path) -> None:
    if form.startswith("pettingzoo"):
        # The page asks for `import corner_env` first, on the same table row.
        (row,) = {line for line in TABLE.splitlines() if form in line}
        assert f"after `import corner_env`, `{form}`" in row
        program = f"import corner_env\nimport pettingzoo\nenv = {form}\n"
        kind = "AECEnv" if '"aec"' in form else "ParallelEnv"
        program += f"assert isinstance(env, pettingzoo.{kind}), type(env)\nenv.reset(seed=0)\n"
    else:
        # Nothing but gymnasium imported: the id's module prefix must bring the game in.
        program = f"import gymnasium\nenv = {form}\nobservation, info = env.reset(seed=0)\n"
        program += "assert env.observation_space.contains(observation)\n"
    run_fresh([sys.executable, "-c", program], tmp_path)


def test_the_tables_give_every_registered_form() -> None:
    assert len(MAKE_FORMS) == 4
    assert sum(f.startswith("gymnasium") for f in MAKE_FORMS) == 2


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(set(INLINE_COMMANDS) - set(BLOCK_COMMANDS)))
def test_command_in_the_prose_runs_at_small_size(command: str, tmp_path: Path) -> None:
    run_fresh(small(command), tmp_path)


# --- links and the site ---------------------------------------------------------------------------

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _links(text: str) -> list[str]:
    """The targets of `text`'s Markdown links and images, outside code."""
    return LINK.findall(re.sub(r"`[^`\n]*`", "", _prose(text)))


def slug(heading: str) -> str:
    """The anchor of a heading, as MkDocs (and GitHub, for these pages) writes it."""
    words = re.sub(r"[^\w\s-]", "", heading.replace("`", "")).strip().lower()
    return re.sub(r"[-\s]+", "-", words)


def anchors(page: Path) -> set[str]:
    return {slug(h) for h in re.findall(r"^#+ (.+)$", _prose(page.read_text()), flags=re.M)}


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_every_relative_link_and_image_leads_to_a_file(page: Path) -> None:
    for target in _links(TEXT[page]):
        if re.match(r"[a-z]+:", target):  # a web address: not checked, so as not to need one
            continue
        path, _, anchor = target.partition("#")
        goal = (page.parent / path).resolve() if path else page
        assert goal.is_file(), f"{_name(page)} links to {target}, which is not a file"
        if page.parent == DOCS:  # the site holds docs/ alone
            assert goal.parent == page.parent, f"{_name(page)} links out of docs/: {target}"
        if anchor:
            assert anchor in anchors(goal), f"{_name(page)} links to a missing heading: {target}"


def test_links_are_found_where_pages_have_them() -> None:
    assert "docs/episode.png" in _links(TEXT[REPO / "README.md"])
    assert "results.md#the-planner" in _links(TEXT[REPO / "docs" / "planner.md"])
    assert slug("Learned players at the optimum, and the models shipped in `models/`") == (
        "learned-players-at-the-optimum-and-the-models-shipped-in-models"
    )


def test_every_page_of_docs_is_in_the_site_navigation() -> None:
    config = (REPO / "mkdocs.yml").read_text()
    listed = set(re.findall(r"^  - [^:\n]+: ([\w.-]+\.md)$", config, flags=re.M))
    assert listed == {page.name for page in PAGES if page.parent == DOCS}


def test_the_site_builds_strictly(tmp_path: Path) -> None:
    if importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("material") is None:
        pytest.skip('MkDocs Material is not installed (pip install -e ".[docs]")')
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)]
    run_fresh(command, REPO)
    assert (tmp_path / "index.html").is_file() and (tmp_path / "results" / "index.html").is_file()
