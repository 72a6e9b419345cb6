"""`python -m policies.partition`: bad starts and a missing render extra are refused in one line,
before any map is computed."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from policies import partition

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--size", "4", "--word-size", "2", "--extent", "4"]


@pytest.fixture
def no_work(monkeypatch):
    """Any computation of a map fails the test: a refusal must come before it."""

    def computed(*args, **kwargs):
        raise AssertionError("the map was computed before the refusal")

    monkeypatch.setattr(partition, "compute_partition", computed)


def edge_point(corner_angle: float, r: float, edge: int) -> tuple[float, float]:
    """A point at distance r from the corner on edge E1 (polar angle pi) or E2 (pi + angle)."""
    phi = math.pi if edge == 1 else math.pi + corner_angle
    return (r * math.cos(phi), r * math.sin(phi))


def refusal(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as stop:
        partition.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1, err
    return errors[0]


@pytest.mark.parametrize(
    ("corner_angle", "evader"),
    [
        (math.pi / 2, (0.0, -1.0)),  # E2 of the default corner: the one rounding let through
        (math.pi / 2, (0.0, -3.5)),
        (math.pi / 2, (-1.0, 0.0)),  # E1
        (math.pi / 2, (-1.0, -1.0)),  # inside
        (2.0, edge_point(2.0, 2.0, 2)),
        (0.4, edge_point(0.4, 1.5, 2)),
    ],
)
def test_an_evader_on_the_obstacle_or_its_edges_is_refused(capsys, no_work, corner_angle, evader):
    argv = ["--evader", repr(evader[0]), repr(evader[1]), "--corner-angle", repr(corner_angle)]
    line = refusal(capsys, [*argv, *SMALL])
    assert "--evader" in line and "edges" in line


@pytest.mark.parametrize("evader", [(1e-6, -1.0), (0.0, 0.0), (-1.0, 1e-6)])
def test_an_evader_beside_an_edge_or_at_the_corner_is_drawn(tmp_path, evader):
    out = tmp_path / "partition.png"
    partition.main(["--evader", repr(evader[0]), repr(evader[1]), *SMALL, "--out", str(out)])
    assert out.stat().st_size > 0


def test_a_bad_corner_angle_is_refused_before_the_edge_test(capsys, no_work):
    line = refusal(capsys, ["--evader", "0", "-1", "--corner-angle", "4", *SMALL])
    assert "corner_angle" in line and "(0, pi)" in line


def test_a_missing_render_extra_is_one_line_before_any_work(capsys, monkeypatch, no_work):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` now fails
    with pytest.raises(SystemExit) as stop:
        partition.main(SMALL)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert 'pip install -e ".[render]"' in err and "matplotlib" in err


def test_a_missing_render_extra_in_a_fresh_process_prints_no_traceback(tmp_path):
    """As a user without the extra runs it: one line on stderr, nothing written."""
    block = (
        "import runpy, sys; sys.modules['matplotlib'] = None; "
        "runpy.run_module('policies.partition', run_name='__main__')"
    )
    out = tmp_path / "partition.png"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", block, *SMALL, "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [done.stderr.strip()], done.stderr
    assert 'pip install -e ".[render]"' in done.stderr
    assert "Traceback" not in done.stderr and not out.exists()
