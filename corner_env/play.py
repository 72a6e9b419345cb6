"""Play one episode between the scripted players, save rendered frames, print the outcome.

    python -m corner_env.play [--out reports] [--random-start [--seed 0]] [--gif]

By default both start from the paper's standard configuration (pursuer below the obstacle, evader
on its far side, section IV); `--random-start` draws a seeded random start instead (`--seed`
picks which). The scripted players are deterministic, so the same options give the same episode.
Needs the render extra (from the clone: `pip install -e ".[render]"`).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gymnasium.error import DependencyNotInstalled

from corner_env.corner_tracking import raw_env
from corner_env.render import render_frame, zoom_view
from corner_env.scripted import CornerRushEvader, StarSeekingPursuer

PAPER_START = {"pursuer": (4.0, -4.0), "evader": (-0.6, 1.0)}  # fourth and second quadrants
# A GIF shows every step, in real time, up to this many frames; a longer episode shows every k-th
# step, each for k steps' time, so that the file stays small.
GIF_MAX_FRAMES = 200


def play(out: Path, seed: int, random_start: bool, gif: bool, zoom: bool = True) -> dict[str, Any]:
    """Run the episode; write the last frame, a mid-episode frame and maybe a GIF into `out`.

    With `zoom` every frame shows the part of the arena the whole episode uses (the corner, the
    evader's start and both paths), else the whole arena. To know that part before drawing, the
    episode is played once, then replayed with the same actions (the env is deterministic).
    """
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # draw off-screen, no window needed
    game = raw_env(render_mode="rgb_array")
    pursuer, evader = StarSeekingPursuer(game.config), CornerRushEvader(game.config)
    options = None if random_start else PAPER_START
    observations, info = game.reset(seed=seed, options=options)
    moves = []
    while game.agents:
        actions = {
            "pursuer": pursuer.act(observations["pursuer"]),
            "evader": evader.act(observations["evader"]),
        }
        moves.append(actions)
        observations, _, _, _, infos = game.step(actions)
        info = infos["pursuer"]
    view = zoom_view(game) if zoom else None
    end = game.state()

    steps = len(moves)
    stride = max(1, -(-(steps + 1) // GIF_MAX_FRAMES))
    # Kept frames: the GIF's, the middle one (the bar still tangent to the evader's reachable
    # disc) and the last (the outcome and the whole paths).
    kept = {steps // 2, steps, *(range(0, steps + 1, stride) if gif else ())}
    game.reset(seed=seed, options=options)
    frames = {0: render_frame(game, view)} if 0 in kept else {}
    for step, actions in enumerate(moves, start=1):
        game.step(actions)
        if step in kept:
            frames[step] = render_frame(game, view)
    if not (game.state() == end).all():
        raise RuntimeError("the replayed episode differs from the played one")
    game.close()
    # Imported only now: without pygame the first render above has already raised the env's
    # DependencyNotInstalled, which names the extra to install.
    import pygame

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, frame in (
        ("corner_tracking.png", frames[steps]),
        ("corner_tracking_mid.png", frames[steps // 2]),
    ):
        pygame.image.save(pygame.surfarray.make_surface(frame.swapaxes(0, 1)), str(out / name))
        written.append(out / name)
    if gif:
        shown = [frames[k] for k in sorted(frames) if k % stride == 0 or k == steps]
        seconds = stride * game.config.dt
        written.append(_save_gif(out / "corner_tracking.gif", shown, seconds))
    return {"outcome": info["outcome"], "tracking_time": info["time"], "files": written}


def _save_gif(path: Path, frames: list, seconds_per_frame: float) -> Path:
    try:
        from PIL import Image
    except ImportError as exc:
        raise SystemExit(
            "writing a GIF needs Pillow, from the render extra: from the clone, run "
            '`pip install -e ".[render]"`'
        ) from exc
    images = [Image.fromarray(frame) for frame in frames]
    # The last frame holds a second, so that the outcome can be read before the loop restarts.
    durations = [round(1000 * seconds_per_frame)] * (len(images) - 1) + [1000]
    images[0].save(path, save_all=True, append_images=images[1:], duration=durations, loop=0)
    return path


def main(argv: Sequence[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m corner_env.play",
        description=__doc__.split("\n\n")[0],
        epilog="\n\n".join(__doc__.split("\n\n")[2:]),
    )
    parser.add_argument(
        "--out", type=Path, default=Path("reports"), help="output folder (default: reports)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the random start, a whole number >= 0; needs --random-start (default: 0)",
    )
    parser.add_argument(
        "--random-start", action="store_true", help="seeded random start, not the paper's"
    )
    parser.add_argument(
        "--gif", action="store_true", help="also write an animated GIF, one frame per step"
    )
    parser.add_argument(
        "--no-zoom",
        dest="zoom",
        action="store_false",
        help="draw the whole arena (default: zoom to the part of it the episode uses)",
    )
    args = parser.parse_args(argv)
    if args.seed is not None and not args.random_start:
        parser.error("--seed picks a random start and needs --random-start")
    seed = 0 if args.seed is None else args.seed
    if seed < 0:
        parser.error(f"--seed must be a whole number >= 0, got {seed}")
    try:
        result = play(args.out, seed, args.random_start, args.gif, args.zoom)
    except DependencyNotInstalled as err:
        parser.exit(1, f"{parser.prog}: error: {err}\n")
    print(f"outcome: {result['outcome']}")
    print(f"tracking time: {result['tracking_time']:.2f} s")
    for path in result["files"]:
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
