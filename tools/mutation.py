"""Mutation testing of the modules that carry the project's results.

    python tools/mutation.py                       # every module, a sample of mutants each
    python tools/mutation.py --module policies/planner.py --max-mutants 40 --seed 1
    python tools/mutation.py --list                # the modules and the tests run for each
    # Does a new test kill the survivor #17 the report listed?
    python tools/mutation.py --module policies/paths.py --mutant 17 --tests tests/test_new.py

A *mutant* is the module with one small fault: a comparison turned (`<` into `<=`, `>` into
`<`), an arithmetic operator swapped (`+` into `-`, `*` into `/`), a number nudged by 3 %, a
sign dropped, `min` and `max` exchanged, `and` and `or` exchanged, a `True` made `False`. Each
mutant is written into a private copy of the repository and the module's tests are run there; a
mutant is *killed* when some test fails (or errors, or runs past the time limit) and *survives*
when the tests still pass. The score is killed / tried. A survivor is either a test gap to close
or a harmless change (an equivalent mutant: `<` against `<=` where the two are never equal, a
tolerance nudged inside its own margin); the report lists each with its line so a person can
tell which.

The run is slow (each mutant runs real tests), so it is not part of `make test`;
`make mutation` runs it. The working tree is never touched: the copy lives in a temporary folder.
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUDGE = 1.03  # factor a numeric constant is multiplied by
# A mutant whose tests run longer than this many times the unmutated run counts as killed (a hang).
TIMEOUT_FACTOR = 3.0
MIN_TIMEOUT_S = 30.0

# Each result-carrying module and the tests that are meant to catch its faults (files, or pytest
# node ids where a file's other tests train models and would cost minutes per mutant).
# What the training modules' results rest on: the wrappers, the winnable rule, value shaping.
TRAINING_TESTS = [
    "tests/test_wrappers.py",
    "tests/test_evaluate.py",
    "tests/test_training.py::test_winnable_starts_are_won_by_the_evader_in_time",
    "tests/test_batched_training.py::test_value_shaping_telescopes_to_the_start_value_by_plan_pursuit",
    "tests/test_training_players.py",
    "tests/test_training_starts.py",
]
# What the engines' results rest on: the pymunk env against closed forms, the batched engine
# against the env bit for bit, the scenarios both engines play.
ENGINE_TESTS = [
    "tests/test_env.py",
    "tests/test_env_physics.py",
    "tests/test_env_properties.py",
    "tests/test_batched.py",
    "tests/test_scenarios.py",
]
# What the planner's results rest on: its values against closed forms and an independent grid
# search, its plans' paths, the bulk values against the plans game by game.
PLANNER_TESTS = [
    "tests/test_planner.py",
    "tests/test_planner_paths.py",
    "tests/test_planner_winner.py",
    "tests/test_planner_vs_grid.py",
    "tests/test_planner_bulk.py",
]
RENDER_TESTS = [
    "tests/test_env.py::test_render_test",
    "tests/test_env.py::test_rgb_frame_shows_obstacle_star_sight_line_and_bar",
    "tests/test_env.py::test_render_without_mode_warns_and_returns_none",
    "tests/test_env.py::test_human_render_draws_each_step_headless",
    "tests/test_env.py::test_the_render_fills_the_obstacle_and_s_star_to_the_arenas_corners",
    "tests/test_env.py::test_a_finite_sensing_range_is_drawn_around_the_pursuer",
    "tests/test_env.py::test_no_bar_is_drawn_for_a_pursuer_in_the_closed_s_star",
    "tests/test_figures.py::test_zoomed_render_frames_the_agents_with_a_round_scale_bar",
    "tests/test_figures.py::test_zoom_never_shows_the_arena_smaller_than_render",
    "tests/test_figures.py::test_render_frame_rejects_bad_input",
    "tests/test_figures.py::test_the_zoomed_view_frames_the_corner_the_start_and_both_trails",
    "tests/test_figures.py::test_the_scale_bar_of_the_closest_zoom_is_a_round_length",
]
MODULE_TESTS: dict[str, list[str]] = {
    "corner_env/rules.py": ENGINE_TESTS,
    "corner_env/world.py": ENGINE_TESTS,
    "corner_env/starts.py": ENGINE_TESTS,
    "corner_env/config.py": ENGINE_TESTS,
    "corner_env/corner_tracking.py": ENGINE_TESTS,
    "corner_env/render.py": RENDER_TESTS,
    "corner_env/geometry.py": [
        "tests/test_env_geometry.py",
        "tests/test_env.py",
        "tests/test_players.py",
        "tests/test_wrappers.py",
    ],
    "policies/solver.py": PLANNER_TESTS,
    "policies/value.py": [*PLANNER_TESTS, "tests/test_scenarios.py"],
    "policies/planner.py": [*PLANNER_TESTS, "tests/test_spirals.py"],
    "policies/spirals.py": [
        "tests/test_planner.py",
        "tests/test_planner_paths.py",
        "tests/test_planner_cache.py",
        "tests/test_planner_vs_grid.py",
        "tests/test_spirals.py",
    ],
    "policies/paths.py": [
        "tests/test_planner_paths.py",
        "tests/test_planner.py",
    ],
    "policies/players.py": [
        "tests/test_players.py",
        "tests/test_evaluate.py",
        "tests/test_wrappers.py",
    ],
    "training/evaluation/evaluate.py": [
        "tests/test_evaluate.py",
        "tests/test_score_cards.py",
    ],
    "policies/starts.py": [*TRAINING_TESTS, "tests/test_batched_training.py"],
    "training/layers/starts.py": [*TRAINING_TESTS, "tests/test_batched_training.py"],
    "training/layers/wrappers.py": [
        *TRAINING_TESTS,
        "tests/test_batched_training.py",
        "tests/test_imitation.py",
    ],
    "training/players/registry.py": [
        *TRAINING_TESTS,
        "tests/test_batched_model_players.py",
        "tests/test_registries.py",
    ],
    "training/players/model_players.py": [
        *TRAINING_TESTS,
        "tests/test_batched_model_players.py",
        "tests/test_model_players.py",
    ],
    "training/sb3/algorithms.py": [
        "tests/test_registries.py",
        # Which algorithms imitation fits: a refusal names them.
        "tests/test_imitation.py::test_imitation_options_out_of_range_are_refused_in_one_line",
    ],
    "training/layers/game_randomisation.py": ["tests/test_game_randomisation.py"],
    "training/sb3/imitation.py": ["tests/test_imitation.py"],
}
# Where a module is mostly command-line plumbing, only these top-level functions and classes are
# mutated: the ones the results rest on (how a model and a pool play).
MODULE_SCOPES: dict[str, frozenset[str]] = {
    "training/players/model_players.py": frozenset({"PolicyPlayer"}),
    "training/players/registry.py": frozenset({"OpponentPool"}),
}
# Calls whose arguments are messages: a fault there changes what is said, not what is computed.
_MESSAGE_CALLS = frozenset({"print", "warn", "error", "warning", "info", "debug", "exception"})

_COMPARE_SWAPS: dict[type, type] = {
    ast.Lt: ast.LtE,
    ast.LtE: ast.Lt,
    ast.Gt: ast.GtE,
    ast.GtE: ast.Gt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
}
_BINOP_SWAPS: dict[type, type] = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
}
_NAME_SWAPS = {"min": "max", "max": "min", "minimum": "maximum", "maximum": "minimum"}


@dataclass(frozen=True)
class Mutant:
    """One fault: the `index`-th mutable place of the module, changed as `description` says."""

    index: int
    line: int
    description: str


def _places(tree: ast.AST) -> Iterator[tuple[ast.AST, str]]:
    """Every node a mutation applies to, with what the mutation does, in a fixed order."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare) and type(node.ops[0]) in _COMPARE_SWAPS:
            new = _COMPARE_SWAPS[type(node.ops[0])].__name__
            yield node, f"{type(node.ops[0]).__name__} -> {new}"
        elif isinstance(node, ast.BinOp) and type(node.op) in _BINOP_SWAPS:
            yield node, f"{type(node.op).__name__} -> {_BINOP_SWAPS[type(node.op)].__name__}"
        elif isinstance(node, ast.BoolOp):
            swapped = "Or" if isinstance(node.op, ast.And) else "And"
            yield node, f"{type(node.op).__name__} -> {swapped}"
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            yield node, "drop unary minus"
        elif (
            isinstance(node, ast.Constant)
            and isinstance(node.value, float)
            and node.value not in (0.0, 1.0)
        ):
            yield node, f"{node.value!r} * {NUDGE}"
        elif isinstance(node, ast.Constant) and node.value is True:
            yield node, "True -> False"
        elif isinstance(node, ast.Name) and node.id in _NAME_SWAPS:
            yield node, f"{node.id} -> {_NAME_SWAPS[node.id]}"
        elif isinstance(node, ast.Attribute) and node.attr in _NAME_SWAPS:
            yield node, f".{node.attr} -> .{_NAME_SWAPS[node.attr]}"


def _is_message_call(node: ast.AST) -> bool:
    if not isinstance(node, ast.Call):
        return False
    func = node.func
    name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", None)
    return name in _MESSAGE_CALLS


def _skip(tree: ast.AST, scope: frozenset[str] | None = None) -> set[int]:
    """Ids of nodes where faults change no result: inside f-strings, raise statements and message
    calls (print, warnings.warn, logging, parser.error), and, given a `scope`, outside the
    top-level functions and classes it names."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.JoinedStr, ast.Raise)) or _is_message_call(node):
            skipped.update(id(child) for child in ast.walk(node))
    if scope is not None and isinstance(tree, ast.Module):
        for statement in tree.body:
            if getattr(statement, "name", None) not in scope:
                skipped.update(id(child) for child in ast.walk(statement))
    return skipped


def mutants(source: str, scope: frozenset[str] | None = None) -> list[Mutant]:
    """The module's mutants, one per mutable place (within `scope`'s top-level names if given)."""
    tree = ast.parse(source)
    skipped = _skip(tree, scope)
    found = []
    for index, (node, description) in enumerate(_places(tree)):
        if id(node) not in skipped:
            found.append(Mutant(index, getattr(node, "lineno", 0), description))
    return found


def apply(source: str, mutant: Mutant) -> str:
    """The module's source with `mutant`'s one change."""
    tree = ast.parse(source)
    for index, (node, _) in enumerate(_places(tree)):
        if index != mutant.index:
            continue
        if isinstance(node, ast.Compare):
            node.ops[0] = _COMPARE_SWAPS[type(node.ops[0])]()
        elif isinstance(node, ast.BinOp):
            node.op = _BINOP_SWAPS[type(node.op)]()
        elif isinstance(node, ast.BoolOp):
            node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
        elif isinstance(node, ast.UnaryOp):
            node.op = ast.UAdd()
        elif isinstance(node, ast.Constant) and node.value is True:
            node.value = False
        elif isinstance(node, ast.Constant):
            node.value = node.value * NUDGE
        elif isinstance(node, ast.Name):
            node.id = _NAME_SWAPS[node.id]
        elif isinstance(node, ast.Attribute):
            node.attr = _NAME_SWAPS[node.attr]
        return ast.unparse(ast.fix_missing_locations(copy.deepcopy(tree)))
    raise ValueError(f"mutant index {mutant.index} not found")


def run_tests(workdir: Path, tests: list[str], timeout_s: float | None) -> tuple[bool, float]:
    """Whether the tests pass in `workdir` within `timeout_s`, and how long they took."""
    start = time.perf_counter()
    # -n 0: one process per mutant, whatever addopts may add; the run's parallelism is the user's.
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider"]
    # A fresh spiral-table cache per run: with the user's cached table a mutant's own tabulation
    # (policies/spirals.py) would never run, and no mutant may write the user's cache.
    cache = workdir / ".spiral-cache"
    shutil.rmtree(cache, ignore_errors=True)
    # A fresh numba cache per run too: numba keys a cached kernel on its own file alone, so the
    # batched engine's kernel (corner_env/batched.py) would keep the unmutated rules and world
    # constants it compiled in, and a mutant of those modules would never reach it.
    numba_cache = workdir / ".numba-cache"
    shutil.rmtree(numba_cache, ignore_errors=True)
    env = {
        **os.environ,
        "SDL_VIDEODRIVER": "dummy",
        "PYTHONDONTWRITEBYTECODE": "1",
        "CORNER_TRACKING_CACHE": str(cache),
        "NUMBA_CACHE_DIR": str(numba_cache),
    }
    try:
        result = subprocess.run(
            [*command, *tests],
            cwd=workdir,
            env=env,
            capture_output=True,
            timeout=timeout_s,
            check=False,
        )
        passed = result.returncode == 0
    except subprocess.TimeoutExpired:
        passed = False
    return passed, time.perf_counter() - start


def _copy_tree(target: Path) -> None:
    ignore = shutil.ignore_patterns(".git", ".venv", "runs", "reports", "__pycache__", "*.egg-info")
    shutil.copytree(ROOT, target, ignore=ignore)


def main(argv: list[str] | None = None) -> dict:
    summary = __doc__.split("\n\n")[0]
    parser = argparse.ArgumentParser(prog="python tools/mutation.py", description=summary)
    parser.add_argument("--module", action="append", help="module path (repeatable; default: all)")
    parser.add_argument("--max-mutants", type=int, default=25, help="mutants sampled per module")
    parser.add_argument("--seed", type=int, default=0, help="seed of the mutant sample")
    parser.add_argument(
        "--mutant", type=int, action="append", help="run this mutant index only (repeatable)"
    )
    parser.add_argument(
        "--tests", action="append", help="run these tests instead of the module's (repeatable)"
    )
    parser.add_argument("--json", type=Path, help="write the report here")
    parser.add_argument("--list", action="store_true", help="list the modules and their tests")
    args = parser.parse_args(argv)
    if args.max_mutants < 1:
        parser.error(f"--max-mutants must be >= 1, got {args.max_mutants}")
    modules = args.module or list(MODULE_TESTS)
    unknown = [m for m in modules if m not in MODULE_TESTS]
    if unknown:
        parser.error(f"--module must be one of {sorted(MODULE_TESTS)}, got {unknown}")
    if args.list:
        for module in modules:
            print(module, "<-", " ".join(MODULE_TESTS[module]))
        return {}

    report: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "repo"
        _copy_tree(work)
        for module in modules:
            tests = args.tests or MODULE_TESTS[module]
            original = (ROOT / module).read_text()
            passed, seconds = run_tests(work, tests, None)
            if not passed:
                print(f"{module}: its tests fail on the unmutated code; skipped", flush=True)
                continue
            found = mutants(original, MODULE_SCOPES.get(module))
            timeout_s = max(MIN_TIMEOUT_S, TIMEOUT_FACTOR * seconds)
            if args.mutant:
                sample = [m for m in found if m.index in args.mutant]
            else:
                sample = random.Random(args.seed).sample(found, min(args.max_mutants, len(found)))
            survivors = []
            for mutant in sorted(sample, key=lambda m: m.index):
                (work / module).write_text(apply(original, mutant))
                survived, _ = run_tests(work, tests, timeout_s)
                if survived:
                    survivors.append(
                        {"index": mutant.index, "line": mutant.line, "mutation": mutant.description}
                    )
                    code = original.splitlines()[mutant.line - 1].strip()
                    print(
                        f"  survived #{mutant.index} {module}:{mutant.line} {mutant.description}"
                        f"  | {code}",
                        flush=True,
                    )
            (work / module).write_text(original)
            killed = len(sample) - len(survivors)
            report[module] = {
                "mutable_places": len(found),
                "tried": len(sample),
                "killed": killed,
                "score": killed / len(sample) if sample else None,
                "survivors": survivors,
                "tests": tests,
                "seconds_per_run": round(seconds, 1),
            }
            print(f"{module}: {killed}/{len(sample)} killed ({len(found)} places)", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
    return report


if __name__ == "__main__":
    main()
