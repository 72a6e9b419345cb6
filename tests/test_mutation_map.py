"""The mutation check's map (tools/mutation.py): each result-carrying module it names is a file of
the repository, each test it runs for one is a test pytest collects, and each mutant's run starts
with caches of its own (else a compiled kernel keeps the unmutated code)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tools import mutation

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module", sorted(mutation.MODULE_TESTS))
def test_every_mapped_module_is_a_file_of_the_repository(module: str) -> None:
    assert (ROOT / module).is_file(), f"{module} is in MODULE_TESTS but no such file"
    assert module.endswith(".py")
    assert mutation.MODULE_TESTS[module], f"{module} has no tests"


@pytest.mark.parametrize("module", sorted(mutation.MODULE_SCOPES))
def test_every_scope_names_top_level_definitions_of_its_module(module: str) -> None:
    assert module in mutation.MODULE_TESTS
    tree = ast.parse((ROOT / module).read_text())
    defined = {getattr(statement, "name", None) for statement in tree.body}
    assert mutation.MODULE_SCOPES[module] <= defined


def test_every_mapped_test_is_collected() -> None:
    tests = sorted({test for listed in mutation.MODULE_TESTS.values() for test in listed})
    # pytest exits with status 4 and names the path where a file or node id is not found.
    collected = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", *tests],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert collected.returncode == 0, collected.stdout[-2000:] + collected.stderr[-2000:]
    ids = collected.stdout.splitlines()
    for test in tests:
        # A node id without its parameters stands for all of them.
        assert any(line == test or line.startswith((f"{test}::", f"{test}[")) for line in ids), test


def test_the_list_names_every_module_with_its_tests(capsys: pytest.CaptureFixture[str]) -> None:
    assert mutation.main(["--list"]) == {}
    listed = dict(line.split(" <- ") for line in capsys.readouterr().out.splitlines())
    assert {module: tests.split() for module, tests in listed.items()} == mutation.MODULE_TESTS


def test_each_run_starts_without_an_earlier_runs_numba_cache(tmp_path: Path) -> None:
    # The probe fails where the run's numba cache folder holds anything, then leaves a file in it:
    # the second run passes only if the first one's file is gone.
    (tmp_path / "test_probe.py").write_text(
        "import os\n"
        "from pathlib import Path\n\n"
        "def test_probe():\n"
        "    cache = Path(os.environ['NUMBA_CACHE_DIR'])\n"
        "    assert not cache.exists() or not any(cache.iterdir())\n"
        "    cache.mkdir(parents=True, exist_ok=True)\n"
        "    (cache / 'kernel.nbi').write_text('compiled')\n"
    )
    for _ in range(2):
        passed, _ = mutation.run_tests(tmp_path, ["test_probe.py"], 60.0)
        assert passed
