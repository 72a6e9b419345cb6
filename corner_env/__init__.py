"""corner_env: the corner tracking pursuit-evasion game (PettingZoo and Gymnasium).

Importing the package registers the game with PettingZoo's registry as
``corner_env/corner_tracking_v1`` (both ``"parallel"`` and ``"aec"``) and its single-agent views
with Gymnasium's: ``corner_env/CornerTrackingPursuer-v1`` (the pursuer learns, against the
scripted `CornerRushEvader`) and ``corner_env/CornerTrackingEvader-v1`` (the evader learns,
against the scripted `StarSeekingPursuer`). `gymnasium.make(id, starts=sampler)` starts every
episode where a start sampler says (`corner_env.starts.StartSampler`; `policies.WinnableStarts`
keeps the starts the learner can win: see `SingleAgentEnv`); `gymnasium.make_vec(id,
num_envs=64)` builds the batched engine's `RoleVectorEnv` against the same scripted opponent,
with a batched start sampler as its `starts` (`corner_env.vector.role_vector_env`;
`policies.BatchedWinnableStarts`).

The batched engine and its vector envs (`BatchedGame`, `RoleVectorEnv`, `TwoRoleVectorEnv`,
`PerGamePlayers`) are exported too, loaded on first use.
"""

import gymnasium
import pettingzoo

# The distribution's version (pyproject.toml reads it from here); policies and training share it.
__version__ = "0.1.0"

from corner_env.config import CONTACT_GAP, GameConfig
from corner_env.corner_tracking import env, parallel_env, raw_env
from corner_env.rules import Observation, Role, check_role, decode_observation, other_role
from corner_env.scripted import CornerRushEvader, StarSeekingPursuer
from corner_env.single_agent import SingleAgentEnv
from corner_env.starts import draw_positions
from corner_env.world import LOS_TOLERANCE

__all__ = [
    "CONTACT_GAP",
    "LOS_TOLERANCE",
    "BatchedGame",
    "CornerRushEvader",
    "GameConfig",
    "Observation",
    "PerGamePlayers",
    "Role",
    "RoleVectorEnv",
    "SingleAgentEnv",
    "StarSeekingPursuer",
    "TwoRoleVectorEnv",
    "__version__",
    "check_role",
    "decode_observation",
    "draw_positions",
    "env",
    "other_role",
    "parallel_env",
    "raw_env",
]

PETTINGZOO_ID = "corner_env/corner_tracking_v1"
pettingzoo.register(
    "parallel", PETTINGZOO_ID, entry_point="corner_env.corner_tracking:parallel_env"
)
pettingzoo.register("aec", PETTINGZOO_ID, entry_point="corner_env.corner_tracking:env")
# Without Gymnasium's passive env checker: it marks its first reset() as checked before calling
# it, so a first reset that raises (a refused start) left the made env unusable ("TypeError:
# cannot unpack non-iterable NoneType object" at the next step). The suite runs Gymnasium's full
# check_env on both views instead; `gymnasium.make(..., disable_env_checker=False)` brings the
# passive checker back, with that trap.
for _role in ("pursuer", "evader"):
    gymnasium.register(
        f"corner_env/CornerTracking{_role.capitalize()}-v1",
        entry_point="corner_env.single_agent:single_agent_env",
        vector_entry_point="corner_env.vector:role_vector_env",
        kwargs={"role": _role},
        disable_env_checker=True,
    )

# The batched engine and its vector envs load on first use: they bring numba (a quarter of a second
# to import), which the pymunk env does without.
_BATCHED = {
    "BatchedGame": "corner_env.batched",
    "PerGamePlayers": "corner_env.vector",
    "RoleVectorEnv": "corner_env.vector",
    "TwoRoleVectorEnv": "corner_env.vector",
}


def __getattr__(name: str) -> object:
    if name in _BATCHED:
        import importlib

        return getattr(importlib.import_module(_BATCHED[name]), name)
    raise AttributeError(f"module 'corner_env' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's names and the lazily loaded ones, which `__getattr__` brings on first use."""
    return sorted({*globals(), *_BATCHED})
