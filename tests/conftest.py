"""Shared test set-up."""

import os

# pygame draws off-screen under the dummy video driver; PettingZoo's render_test opens a "human"
# window first, which would fail on a machine without a display. Set before pygame starts SDL.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

# One thread for torch's small networks (and for the commands the tests run, which inherit it):
# its thread pool gains nothing on them and, where other jobs keep the cores busy, its threads
# wait for each other, several times slower. Set before torch is first imported.
os.environ.setdefault("OMP_NUM_THREADS", "1")
