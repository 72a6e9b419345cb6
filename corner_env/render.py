"""Pictures of corner tracking: the pygame rendering of the env's frames.

`render_frame` draws a game as the env's `render()` draws it, `zoom_view` frames the place where
the agents are, `Window` shows frames in "human" mode. pygame (the `render` extra) is imported
only when something is drawn.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from gymnasium.error import DependencyNotInstalled

from corner_env import colours
from corner_env.config import GameConfig
from corner_env.geometry import bar_angle, polar_angle, reflect_across_bisector
from corner_env.world import wedge_vertices

__all__ = [
    "Frame",
    "RenderView",
    "Rendered",
    "Window",
    "draw",
    "render_frame",
    "zoom_view",
]

WINDOW_SIZE = 640  # pixels, square render
DRAWN_AGENT_RADIUS = 6  # pixels; the agents are points, drawn as dots this size
LEGEND_HEIGHT = 160  # pixels at the top of a zoomed render kept clear of the agents for the legend
ZOOM_MARGIN = 0.75  # length units of free space around what a zoomed render frames
ZOOM_MIN_WIDTH = 3.0  # length units: a zoomed render never frames less than this, side to side
SCALE_BAR_PIXELS = 120  # the scale bar is the round length closest to this on screen


class Frame(NamedTuple):
    """What one rendered frame shows."""

    config: GameConfig
    pursuer: tuple[float, float]
    evader: tuple[float, float]
    pursuer_trail: list[tuple[float, float]]
    evader_trail: list[tuple[float, float]]
    evader_start: tuple[float, float]
    time: float
    los: bool
    outcome: str | None


class RenderView(NamedTuple):
    """The part of the plane a render shows: its left and top edges (world units) and its scale."""

    left: float
    top: float
    pixels_per_unit: float


# The render's colours by what they show (`corner_env.colours` holds them for every picture).
_COLOURS = {
    "background": colours.BACKGROUND,
    "star": colours.STAR,
    "obstacle": colours.OBSTACLE,
    "disc_fill": (*colours.DISC_EDGE, colours.DISC_FILL_ALPHA),
    "disc_edge": colours.DISC_EDGE,
    "bar": colours.BAR,
    "sight": colours.SIGHT,
    "blocked": colours.BLOCKED,
    "pursuer": colours.PURSUER,
    "evader": colours.EVADER,
    "pursuer_trail": colours.PURSUER_TRAIL,
    "evader_trail": colours.EVADER_TRAIL,
    "text": colours.TEXT,
    "sensing": colours.PURSUER_TRAIL,
}

_LEGEND = (
    ("pursuer", "pursuer (dot: now, ring: start)"),
    ("evader", "evader (dot: now, ring: start)"),
    ("star", "star region S*"),
    ("disc_edge", "evader's reachable disc"),
    ("bar", "bar: stay on S*'s side of it"),
    ("sight", "line of sight (red: broken)"),
)


@runtime_checkable
class Rendered(Protocol):
    """A game `render_frame` and `zoom_view` can draw: the env (`corner_env.raw_env`)."""

    render_mode: str | None

    def frame(self) -> Frame | None:
        """What a render shows now; None before the first reset."""
        ...


def _frame_of(game: object, what: str) -> Frame:
    if not isinstance(game, Rendered):
        raise TypeError(f"game must be a corner_env raw_env (parallel_env()), got {type(game)}")
    if game.render_mode is None:
        raise ValueError(f'{what} needs an env made with render_mode="rgb_array" or "human"')
    frame = game.frame()
    if frame is None:
        raise ValueError(f"call reset() before {what}()")
    return frame


def render_frame(game: Rendered, view: RenderView | None = None) -> np.ndarray:
    """The game drawn as `render()` draws it, an RGB array (H, W, 3) of uint8, in any render_mode.

    `view` is the part of the plane shown: the whole arena by default, as `render()` shows it, or
    `zoom_view(game)` for the place where the agents are. The env must have a render_mode: only
    then does it keep the agents' trails.
    """
    if not isinstance(game, Rendered):
        raise TypeError(f"game must be a corner_env raw_env (parallel_env()), got {type(game)}")
    if view is not None and not isinstance(view, RenderView):
        raise TypeError(f"view must be None or a RenderView (see zoom_view), got {type(view)}")
    frame = _frame_of(game, "render_frame")
    return draw(frame, view or _arena_view(frame.config))


def draw(frame: Frame, view: RenderView) -> np.ndarray:
    """`frame` drawn in `view`: an RGB array (WINDOW_SIZE, WINDOW_SIZE, 3) of uint8."""
    pygame = _pygame()
    canvas = _canvas(pygame, frame, view)
    return np.ascontiguousarray(np.transpose(pygame.surfarray.array3d(canvas), (1, 0, 2)))


class Window:
    """The "human" render mode's window, shown at `fps` frames per second at most."""

    def __init__(self, fps: int) -> None:
        self._pygame = pygame = _pygame()
        self._fps = fps
        pygame.display.init()
        pygame.display.set_caption("corner tracking")
        self._screen = pygame.display.set_mode((WINDOW_SIZE, WINDOW_SIZE))
        self._clock = pygame.time.Clock()

    def show(self, frame: Frame) -> None:
        """Draw `frame` over the whole arena in the window, keeping to the frame rate."""
        self._screen.blit(_canvas(self._pygame, frame, _arena_view(frame.config)), (0, 0))
        self._pygame.event.pump()
        self._pygame.display.flip()
        self._clock.tick(self._fps)

    def close(self) -> None:
        """Close the window."""
        self._pygame.display.quit()


def zoom_view(game: Rendered) -> RenderView:
    """A view framing the corner, the evader's start and both agents' trails so far.

    ZOOM_MARGIN of free space is kept around them, at least ZOOM_MIN_WIDTH is shown, and the top
    LEGEND_HEIGHT pixels stay clear of them for the legend; where that would show the arena
    smaller than `render()` does, the view is the whole arena. Taken at the end of an episode it
    frames the whole episode (`corner_env.play` replays the episode in it). The env must have a
    render_mode, as for `render_frame`: only then does it keep the trails.
    """
    frame = _frame_of(game, "zoom_view")
    points = np.array([(0.0, 0.0), frame.evader_start, *frame.pursuer_trail, *frame.evader_trail])
    half = frame.config.arena_half_width
    low = np.clip(points.min(axis=0) - ZOOM_MARGIN, -half, half)
    high = np.clip(points.max(axis=0) + ZOOM_MARGIN, -half, half)
    centre = 0.5 * (low + high)
    size = np.maximum(high - low, ZOOM_MIN_WIDTH)
    below_legend = WINDOW_SIZE - LEGEND_HEIGHT
    scale = min(WINDOW_SIZE / size[0], below_legend / size[1])
    arena = _arena_view(frame.config)
    if scale <= arena.pixels_per_unit:  # the agents span the arena: zooming would shrink it
        return arena
    return RenderView(
        left=float(centre[0] - 0.5 * WINDOW_SIZE / scale),
        top=float(centre[1] + (LEGEND_HEIGHT + 0.5 * below_legend) / scale),
        pixels_per_unit=float(scale),
    )


def _arena_view(config: GameConfig) -> RenderView:
    half = config.arena_half_width
    return RenderView(-half, half, WINDOW_SIZE / (2.0 * half))


def _pygame() -> Any:
    try:
        import pygame
    except ImportError as exc:
        raise DependencyNotInstalled(
            "pygame-ce is not installed, from the render extra: from the clone, run "
            '`pip install -e ".[render]"`'
        ) from exc
    return pygame


@functools.cache
def _font(pygame: Any) -> Any:
    """The legend's font, made once: pygame's default font at 22 pixels."""
    pygame.font.init()
    return pygame.font.Font(None, 22)


def _canvas(pygame: Any, frame: Frame, view: RenderView) -> Any:
    canvas = pygame.Surface((WINDOW_SIZE, WINDOW_SIZE))
    _draw_game(pygame, canvas, _font(pygame), frame, view)
    return canvas


def _draw_game(pygame: Any, canvas: Any, font: Any, frame: Frame, view: RenderView) -> None:
    """Draw S*, the reachable disc, the bar, the obstacle, the sight line, trails and agents."""
    config = frame.config
    alpha, half = config.corner_angle, config.arena_half_width
    scale = view.pixels_per_unit
    far = 2.0 * half  # past the edge of any view: wedges and the bar drawn this long leave it

    def to_screen(point: tuple[float, float]) -> tuple[float, float]:
        return ((point[0] - view.left) * scale, (view.top - point[1]) * scale)

    canvas.fill(_COLOURS["background"])
    star = [(-x, -y) for x, y in wedge_vertices(alpha, far)]  # S* is the obstacle turned
    pygame.draw.polygon(canvas, _COLOURS["star"], [to_screen(v) for v in star])

    reach = config.evader_speed * frame.time * scale
    centre = to_screen(frame.evader_start)
    if reach >= 1.0:
        overlay = pygame.Surface((WINDOW_SIZE, WINDOW_SIZE), pygame.SRCALPHA)
        pygame.draw.circle(overlay, _COLOURS["disc_fill"], centre, reach)
        canvas.blit(overlay, (0, 0))
        pygame.draw.circle(canvas, _COLOURS["disc_edge"], centre, reach, width=2)

    direction = _bar_direction(frame)
    if direction is not None:
        ends = [
            (far * direction[0], far * direction[1]),
            (-far * direction[0], -far * direction[1]),
        ]
        pygame.draw.line(canvas, _COLOURS["bar"], to_screen(ends[0]), to_screen(ends[1]), width=3)

    # A finite sensing range: the circle the pursuer sees within. Drawn only where part of the
    # view lies outside it (its radius is then at most the view's diagonal).
    pursuer_on_screen = to_screen(frame.pursuer)
    sensing = config.sensing_range * scale
    farthest = max(
        math.hypot(pursuer_on_screen[0] - x, pursuer_on_screen[1] - y)
        for x in (0, WINDOW_SIZE)
        for y in (0, WINDOW_SIZE)
    )
    if sensing < farthest:
        pygame.draw.circle(canvas, _COLOURS["sensing"], pursuer_on_screen, sensing, width=2)

    # The obstacle goes over the disc, the bar and the range: they only matter in free space.
    pygame.draw.polygon(
        canvas, _COLOURS["obstacle"], [to_screen(v) for v in wedge_vertices(alpha, far)]
    )

    sight = _COLOURS["sight"] if frame.los else _COLOURS["blocked"]
    pygame.draw.line(canvas, sight, to_screen(frame.pursuer), to_screen(frame.evader), width=2)
    for trail, colour in (
        (frame.pursuer_trail, _COLOURS["pursuer_trail"]),
        (frame.evader_trail, _COLOURS["evader_trail"]),
    ):
        if len(trail) > 1:
            pygame.draw.lines(canvas, colour, False, [to_screen(p) for p in trail], width=2)
        pygame.draw.circle(canvas, colour, to_screen(trail[0]), DRAWN_AGENT_RADIUS, width=2)
    pygame.draw.circle(canvas, _COLOURS["pursuer"], to_screen(frame.pursuer), DRAWN_AGENT_RADIUS)
    pygame.draw.circle(canvas, _COLOURS["evader"], to_screen(frame.evader), DRAWN_AGENT_RADIUS)

    # A zoomed view can reach past the arena: the walls there are as solid as the obstacle.
    left, top = to_screen((-half, half))
    right, bottom = to_screen((half, -half))
    for x0, y0, x1, y1 in (
        (0, 0, left, WINDOW_SIZE),
        (right, 0, WINDOW_SIZE, WINDOW_SIZE),
        (0, 0, WINDOW_SIZE, top),
        (0, bottom, WINDOW_SIZE, WINDOW_SIZE),
    ):
        if x1 - x0 >= 1.0 and y1 - y0 >= 1.0:
            pygame.draw.rect(canvas, _COLOURS["obstacle"], pygame.Rect(x0, y0, x1 - x0, y1 - y0))

    status = "in sight" if frame.los else "out of sight"
    text = f"t = {frame.time:5.2f} s / {config.horizon:.2f} s   {status}"
    if frame.outcome is not None:
        text += f"   outcome: {frame.outcome}"
    canvas.blit(font.render(text, True, _COLOURS["text"]), (10, 10))
    # The legend lists only what this frame draws: no bar before the first move or from S*, no
    # disc while it is under a pixel.
    drawn = {"bar": direction is not None, "disc_edge": reach >= 1.0}
    legend = tuple(row for row in _LEGEND if drawn.get(row[0], True))
    if math.isfinite(config.sensing_range):
        legend += (("sensing", f"pursuer's sensing range ({config.sensing_range:g})"),)
    for row, (shown, label) in enumerate(legend):
        y = 40 + 20 * row
        pygame.draw.line(canvas, _COLOURS[shown], (12, y), (36, y), width=4)
        canvas.blit(font.render(label, True, _COLOURS["text"]), (44, y - 7))
    _draw_scale_bar(pygame, canvas, font, scale)


def _draw_scale_bar(pygame: Any, canvas: Any, font: Any, scale: float) -> None:
    """A round length (1, 2 or 5 times a power of ten) near SCALE_BAR_PIXELS long, bottom left,
    on a patch of background so that it reads over the obstacle as well as over free space."""
    target = SCALE_BAR_PIXELS / scale
    power = 10.0 ** math.floor(math.log10(target))
    length = min((m * power for m in (1.0, 2.0, 5.0, 10.0)), key=lambda v: abs(v - target))
    pixels = length * scale
    label = font.render(
        f"{length:g} length unit{'' if length == 1 else 's'}", True, _COLOURS["text"]
    )
    width = max(pixels, label.get_width()) + 16
    box = pygame.Rect(8, WINDOW_SIZE - 48, width, 40)
    pygame.draw.rect(canvas, _COLOURS["background"], box)
    y = WINDOW_SIZE - 16
    x0, x1 = 16, 16 + pixels
    pygame.draw.line(canvas, _COLOURS["text"], (x0, y), (x1, y), width=3)
    for x in (x0, x1):
        pygame.draw.line(canvas, _COLOURS["text"], (x, y - 6), (x, y + 6), width=2)
    canvas.blit(label, (x0, WINDOW_SIZE - 42))


def _bar_direction(frame: Frame) -> tuple[float, float] | None:
    """Unit vector along the bar the pursuer must stay ahead of; None once the pursuer is in S*,
    or once the reachable disc covers the corner: then no place outside S* keeps it all in sight
    and the bar no longer marks anything."""
    alpha = frame.config.corner_angle
    pursuer_angle = float(polar_angle(frame.pursuer[0], frame.pursuer[1], alpha))
    if 0.0 <= pursuer_angle <= alpha:
        return None
    if frame.config.evader_speed * frame.time >= math.hypot(*frame.evader_start):
        return None
    if pursuer_angle < 0.0:  # lower component: the bar as the paper states it
        angle = float(bar_angle(frame.evader_start, frame.time, frame.config.evader_speed, alpha))
    else:  # upper component: solve in the mirror image, then mirror the bar back
        mirrored = reflect_across_bisector(frame.evader_start, alpha)
        angle = alpha - float(bar_angle(mirrored, frame.time, frame.config.evader_speed, alpha))
    return (math.cos(angle), math.sin(angle))
