"""Play one episode between the scripted players, save rendered frames, print the outcome.

    python -m corner_env.play [--out reports] [--random-start [--seed 0]] [--gif]

By default both start from the paper's standard configuration (pursuer below the obstacle, evader
on its far side, section IV); `--random-start` draws a seeded random start instead (`--seed`
picks which). The scripted players are deterministic, so the same options give the same episode.
Needs the render extra (`pip install "corner-tracking[render]"`).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

from gymnasium.error import DependencyNotInstalled

from corner_env.corner_tracking import raw_env
from corner_env.scripted import CornerRushEvader, StarSeekingPursuer

PAPER_START = {"pursuer": (4.0, -4.0), "evader": (-0.6, 1.0)}  # fourth and second quadrants
SNAPSHOT_STEPS = 10  # steps between the frames kept for the GIF and the mid-episode picture


def play(out: Path, seed: int, random_start: bool, gif: bool) -> dict[str, object]:
    """Run the episode; write the last frame, a mid-episode frame and maybe a GIF into `out`."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # draw off-screen, no window needed
    game = raw_env(render_mode="rgb_array")
    pursuer, evader = StarSeekingPursuer(game.config), CornerRushEvader(game.config)
    observations, info = game.reset(seed=seed, options=None if random_start else PAPER_START)
    frames = [game.render()]
    while game.agents:
        actions = {
            "pursuer": pursuer.act(observations["pursuer"]),
            "evader": evader.act(observations["evader"]),
        }
        observations, _, _, _, infos = game.step(actions)
        info = infos["pursuer"]
        if len(frames) * SNAPSHOT_STEPS <= round(info["time"] / game.config.dt):
            frames.append(game.render())
    last = game.render()
    game.close()
    # Imported only now: without pygame the first render above has already raised the env's
    # DependencyNotInstalled, which names the extra to install.
    import pygame

    out.mkdir(parents=True, exist_ok=True)
    written = []
    # The last frame shows the outcome and the whole trails; one from mid-episode shows the bar
    # still tangent to the evader's reachable disc.
    for name, frame in (
        ("corner_tracking.png", last),
        ("corner_tracking_mid.png", frames[len(frames) // 2]),
    ):
        pygame.image.save(pygame.surfarray.make_surface(frame.swapaxes(0, 1)), str(out / name))
        written.append(out / name)
    if gif:
        written.append(_save_gif(out / "corner_tracking.gif", [*frames, last]))
    return {"outcome": info["outcome"], "tracking_time": info["time"], "files": written}


def _save_gif(path: Path, frames: list) -> Path:
    try:
        from PIL import Image
    except ImportError as exc:
        raise SystemExit(
            'writing a GIF needs Pillow; run `pip install "corner-tracking[render]"`'
        ) from exc
    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=150, loop=0)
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
    parser.add_argument("--gif", action="store_true", help="also write an animated GIF")
    args = parser.parse_args(argv)
    if args.seed is not None and not args.random_start:
        parser.error("--seed picks a random start and needs --random-start")
    seed = 0 if args.seed is None else args.seed
    if seed < 0:
        parser.error(f"--seed must be a whole number >= 0, got {seed}")
    try:
        result = play(args.out, seed, args.random_start, args.gif)
    except DependencyNotInstalled as err:
        parser.exit(1, f"{parser.prog}: error: {err}\n")
    print(f"outcome: {result['outcome']}")
    print(f"tracking time: {result['tracking_time']:.2f} s")
    for path in result["files"]:
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
