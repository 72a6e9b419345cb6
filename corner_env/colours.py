"""One colour per thing the game's pictures show, shared by the env's render and every figure.

Colours are RGB triples of 0-255 ints, what pygame draws with; `unit_rgb` turns one into the 0-1
floats matplotlib takes. The same word, terminal or agent has the same colour in every picture:

- the pursuer is blue, the evader red; S* yellow, the obstacle dark grey, the bar orange;
- in the maps of starts (`policies.partition`), green means the pursuer wins (reaches S*), red
  shaded by t_f* means the evader wins; each optimal word / terminal pair has a fixed colour from
  its terminal's family: greens for "star" (pursuer wins; "S*/star" is S* itself), oranges for
  "bar" (the bar catches the pursuer), purples for "corner" (the evader reaches the corner),
  light grey for "hidden" (the evader is out of sight at the start).
"""

from __future__ import annotations

RGB = tuple[int, int, int]

BACKGROUND: RGB = (250, 250, 247)
OBSTACLE: RGB = (95, 95, 100)
STAR: RGB = (255, 235, 150)
BAR: RGB = (235, 140, 0)
PURSUER: RGB = (30, 90, 200)
EVADER: RGB = (200, 40, 40)
PURSUER_TRAIL: RGB = (130, 165, 225)
EVADER_TRAIL: RGB = (230, 140, 140)
DISC_EDGE: RGB = (210, 70, 60)
DISC_FILL_ALPHA = 45  # of 255: the reachable disc is a light veil over what lies under it
SIGHT: RGB = (40, 165, 70)
BLOCKED: RGB = (220, 40, 40)
TEXT: RGB = (20, 20, 20)

PURSUER_WINS: RGB = (65, 171, 93)
# t_f* where the evader wins runs from dark red (it escapes at once) to a salmon that stays well
# away from white, so that long escapes never look like empty space or the background.
EVADER_WINS_SOON: RGB = (103, 0, 13)
EVADER_WINS_LATE: RGB = (252, 174, 145)

# The planner's words (`policies.planner`), each with one shade of its terminal's family, the same
# shade rank in every family: ST, the commonest, mid; ST-C-ST, the paper's universal path, darkest.
WORDS = ("C", "ST-C", "ST", "C-ST", "ST-C-ST")
_FAMILIES: dict[str, tuple[RGB, ...]] = {
    "star": ((199, 233, 192), (161, 217, 155), (116, 196, 118), (35, 139, 69), (0, 90, 50)),
    "bar": ((253, 208, 162), (253, 174, 107), (253, 141, 60), (217, 72, 1), (140, 45, 4)),
    "corner": ((218, 218, 235), (188, 189, 220), (158, 154, 200), (117, 107, 177), (74, 20, 134)),
}
# "word/terminal" as `policies.partition` names a start's optimal plan, for every pair the planner
# writes, whether or not a given map shows it; a bare terminal where the plan has no word.
WORD_COLOURS: dict[str, RGB] = {
    "S*/star": STAR,  # the pursuer starts in S*
    **{
        f"{word}/{terminal}": shade
        for terminal, shades in _FAMILIES.items()
        for word, shade in zip(WORDS, shades, strict=True)
    },
    "bar": (255, 235, 215),  # the evader starts on the corner: caught at once
    "hidden": (208, 208, 208),  # the evader starts out of sight
}


def word_colour(key: str) -> RGB:
    """The fixed colour of a "word/terminal" key; ValueError for a key the planner never writes."""
    try:
        return WORD_COLOURS[key]
    except KeyError:
        raise ValueError(f"key must be one of {sorted(WORD_COLOURS)}, got {key!r}") from None


def unit_rgb(colour: RGB) -> tuple[float, float, float]:
    """A 0-255 RGB triple as matplotlib's 0-1 floats."""
    return (colour[0] / 255.0, colour[1] / 255.0, colour[2] / 255.0)
