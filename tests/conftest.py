"""Shared test set-up."""

import os

# pygame draws off-screen under the dummy video driver; PettingZoo's render_test opens a "human"
# window first, which would fail on a machine without a display. Set before pygame starts SDL.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
