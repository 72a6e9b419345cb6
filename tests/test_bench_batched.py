"""benchmarks/bench_batched.py's speed table beside VMAS: its VMAS rows where the `bench` extra is
installed, a note and no VMAS rows where it is not, and the "x VMAS" column as the quotient of the
printed rates of the same number of games."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SIZES = ["1", "3"]
# The benchmark started as `python -m` would, optionally with `module` hidden as if not installed.
PROGRAM = (
    "import runpy, sys\n"
    "{hide}"
    "sys.argv = ['bench_batched', '--seconds', '0.01', '--sizes', *{sizes!r}, '--ppo-steps', '0']\n"
    "runpy.run_module('benchmarks.bench_batched', run_name='__main__')\n"
)
ROW = re.compile(r"^\| (.+?) \| (\d+) \| ([\d,]+) \| ([\d,]+) \| ([\d.]+) \| ([\d.]*) \|$", re.M)


def bench(hide: str | None) -> tuple[str, dict[tuple[str, int], tuple[float, str]]]:
    """The benchmark's output in a fresh process (its torch threads stay out of this one), and its
    table: (env, games per step) -> (game steps per CPU second, the x VMAS cell)."""
    program = PROGRAM.format(hide=f"sys.modules[{hide!r}] = None\n" if hide else "", sizes=SIZES)
    done = subprocess.run(
        [sys.executable, "-c", program],
        cwd=ROOT,
        env={**os.environ, "SDL_VIDEODRIVER": "dummy"},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    rows = {
        (name, int(n)): (float(cpu.replace(",", "")), versus)
        for name, n, _, cpu, _, versus in ROW.findall(done.stdout)
    }
    return done.stdout, rows


def test_without_vmas_the_table_says_so_and_has_no_vmas_rows_or_ratios() -> None:
    out, rows = bench(hide="vmas")
    skipped = 'VMAS: not installed, its rows skipped (from the clone: pip install -e ".[bench]")'
    assert skipped in out
    assert ("BatchedGame", 3) in rows
    assert not [name for name, _ in rows if name.startswith("VMAS")]
    assert {versus for _, versus in rows.values()} == {""}


def test_each_batched_row_is_compared_with_vmas_at_its_own_size() -> None:
    pytest.importorskip("vmas")
    out, rows = bench(hide=None)
    assert "VMAS: not installed" not in out
    vmas = {n: cpu for (name, n), (cpu, _) in rows.items() if name.startswith("VMAS")}
    assert sorted(vmas) == [int(n) for n in SIZES]
    compared = 0
    for (name, n), (cpu, versus) in rows.items():
        if name.startswith(("BatchedGame", "RoleVectorEnv")):
            # The printed ratio is the quotient of the rates, to two decimals; the printed rates
            # are rounded to whole steps, which moves their quotient by up to half a step each.
            quotient = cpu / vmas[n]
            rounding = quotient * (0.5 / cpu + 0.5 / vmas[n])
            assert float(versus) == pytest.approx(quotient, abs=0.005 + rounding + quotient * 1e-6)
            compared += 1
        else:  # one game of another env per step: no VMAS row of the same kind to divide by
            assert versus == "", name
    assert compared == 3 * len(SIZES)


def test_vmas_simple_tag_ends_every_game_together_at_the_horizon() -> None:
    """The benchmark restarts VMAS's games all at once when any ends; that is every game's own
    restart only if all end at the same step, the horizon, and none before."""
    pytest.importorskip("vmas")
    import torch

    from benchmarks.bench_batched import VMAS_HORIZON, vmas_simple_tag

    env = vmas_simple_tag(8)
    env.reset()
    assert [agent.name for agent in env.agents] == ["adversary_0", "agent_0"]
    assert not env.world.landmarks
    generator = torch.Generator().manual_seed(1)
    ended_at = []
    for step in range(1, 2 * VMAS_HORIZON + 1):
        # The largest forces, so that agents collide (a catch) and hit the arena's bounds.
        actions = [torch.randint(0, 2, (8, 2), generator=generator) * 2.0 - 1 for _ in range(2)]
        _, _, dones, _ = env.step(actions)
        if dones.any():
            assert dones.all(), step
            ended_at.append(step)
            env.reset()
    assert ended_at == [VMAS_HORIZON, 2 * VMAS_HORIZON]
