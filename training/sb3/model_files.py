"""Loading saved stable-baselines3 models without running code from them: `load_model`.

A model zip is data, so reading one must never execute anything it carries. SB3's own loader
does: every entry of the zip's `data` JSON that was not plain JSON when saved is stored as a
cloudpickle (`":serialized:"`), and `BaseAlgorithm.load` unpickles it unless `custom_objects`
supplies it. Here every entry is supplied: the plain ones as the JSON has them, the pickled ones
rebuilt from what the project knows (the game's spaces, the algorithm's classes, constant
schedules) and checked against the readable fields SB3 writes beside each pickle. A pickled entry
that cannot be rebuilt that way is refused with a one-line ValueError naming it. The tensor files
(`policy.pth`, the optimizers', `pytorch_variables.pth`) load with torch's `weights_only=True`
(SB3 does so itself); a file that needs more is refused, never retried with `weights_only=False`.

Before anything reads a zip, `check_zip_members` bounds it: its size on disk and inflated, its
members' compression and CRCs; its JSON is read with a bounded depth (`training.files`), and a
model whose numbers or tensors are not finite, or whose gamma is no discount factor, is refused.

This module is the only place that opens a model zip; every loader of the project (evaluation,
opponent pools, `--resume`, self-play rounds, plots, the benchmark) goes through `load_model`.

What a model loaded here lacks, next to SB3's own load: the episode statistics of its last
rollouts (`ep_info_buffer` starts empty, so a resumed run's first `rollout/ep_rew_mean` values
cover its new episodes only) and its last observations (SB3 resets the env before training on
anyway). SAC's `train_freq` is taken as every step, which every model of this project uses; its
replay buffer, a pickle in SB3's format, is never loaded (`training.sb3.loop`).
"""

from __future__ import annotations

import functools
import io
import math
import pickle
import re
import warnings
import zipfile
import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from corner_env import SingleAgentEnv
from training.files import parse_json
from training.layers.game_randomisation import SEES_GAME, game_observation_space
from training.layers.wrappers import CanonicalFrame, HeadingActions
from training.sb3.algorithms import ALGORITHMS, algorithm_entry, algorithm_of_policy

SERIALIZED = ":serialized:"  # SB3's mark of a cloudpickled entry in a zip's data JSON
CONSTANT_SCHEDULE = re.compile(r"ConstantSchedule\(val=([^()]+)\)")  # how SB3 prints one
# Bounds on a model zip, far above the project's models (a few hundred KB): what a file may
# weigh on disk and inflate to, so that a small file cannot make a loader read gigabytes.
MAX_MODEL_FILE_BYTES = 256 * 2**20
MAX_MODEL_INFLATED_BYTES = 256 * 2**20
READ_CHUNK = 2**20


def read_model_data(path: str | Path) -> dict[str, Any]:
    """The `data` JSON of the SB3 model zip at `path`, as JSON (nothing in it is unpickled);
    ValueError if `path` is no such zip."""
    return _data_json(read_model_file(path), path)


def read_model_file(path: str | Path, missing: str = "no saved model at {path}") -> bytes:
    """The bytes of a model's file (a zip, or an RLlib module's tensors), refused in one line
    where it is missing (`missing`, with `{path}`) or larger on disk than a model may be."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(missing.format(path=repr(str(path))))
    size = path.stat().st_size
    if size > MAX_MODEL_FILE_BYTES:
        raise ValueError(
            f"{str(path)!r} weighs {size} bytes, more than a model's "
            f"{MAX_MODEL_FILE_BYTES}: refused"
        )
    return path.read_bytes()


def _data_json(raw: bytes, path: str | Path) -> dict[str, Any]:
    check_zip_members(raw, path)
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as archive:
            text = archive.read("data")
    except (zipfile.BadZipFile, KeyError):
        raise ValueError(f"{str(path)!r} is not a stable-baselines3 model zip") from None
    data = parse_json(text, f"{str(path)!r}'s data")
    if not isinstance(data, dict):
        raise ValueError(f"{str(path)!r} is not a stable-baselines3 model zip")
    return data


def check_zip_members(raw: bytes, path: str | Path, limit: int = MAX_MODEL_INFLATED_BYTES) -> None:
    """ValueError, in one line, unless every member of the zip `raw` (the file `path`) is stored
    or deflated, not encrypted, inflates to the size its header states (CRC checked), and all of
    them to at most `limit` bytes in all: read in chunks, so that a zip bomb is refused after
    at most `limit` bytes of work and a chunk of memory, before anything else reads it."""
    name = str(path)
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as archive:
            members = archive.infolist()
            stated = sum(info.file_size for info in members)
            if stated > limit:
                raise ValueError(
                    f"{name!r} inflates to {stated} bytes, more than a model's {limit}: refused"
                )
            for info in members:
                if info.flag_bits & 0x1:
                    raise ValueError(
                        f"{name!r}: its member {info.filename!r} is encrypted: refused"
                    )
                if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                    raise ValueError(
                        f"{name!r}: its member {info.filename!r} uses compression method "
                        f"{info.compress_type}, not stored or deflated: refused"
                    )
                # zipfile stops at the stated size and checks the CRC at the end: a member that
                # inflates to more than it states is an error here, after that many bytes.
                with archive.open(info) as member:
                    while member.read(READ_CHUNK):
                        pass
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as err:
        raise ValueError(f"{name!r} is not a readable zip: {_one_line(err)}") from None


def model_metadata(data: dict[str, Any]) -> dict[str, Any]:
    """What `training.sb3.loop` saved about a model (its `corner_tracking` attribute), or {}."""
    meta = data.get("corner_tracking")
    return meta if isinstance(meta, dict) else {}


# The `corner_tracking` metadata entry of a heading model's action space half-width, and its
# largest value (SB3 needs finite bounds; float32 actions keep headings to 1e-7 of it).
HEADING_BOUND_KEY = "heading_bound"
MAX_HEADING_BOUND = 1e6


def saved_heading_bound(meta: dict[str, Any]) -> float:
    """The half-width of the heading action space a model with this metadata was trained in
    (`training.layers.wrappers.heading_space`): its "heading_bound" entry, 1 (the env's box) where
    it has none. A file is data: an entry that is no number in [1, 1e6] is refused (ValueError)."""
    bound = meta.get(HEADING_BOUND_KEY, 1.0)
    number = isinstance(bound, int | float) and not isinstance(bound, bool)
    if not number or not 1.0 <= bound <= MAX_HEADING_BOUND:
        raise ValueError(f"a model's heading_bound must be a number in [1, 1e6], got {bound!r}")
    return float(bound)


def model_algorithm(path: str | Path) -> str:
    """Which algorithm saved the model at `path` (ValueError if it is not an SB3 PPO/SAC zip)."""
    return _algorithm(read_model_data(path), path)


def _algorithm(data: dict[str, Any], path: str | Path) -> str:
    algorithm = model_metadata(data).get("algorithm")
    if algorithm in ALGORITHMS:
        return str(algorithm)
    # A model saved elsewhere: known by the module its policy class lives in.
    policy_class = data.get("policy_class")
    module = str(policy_class.get("__module__", "")) if isinstance(policy_class, dict) else ""
    found = algorithm_of_policy(module)
    if found is not None:
        return found
    raise ValueError(f"{str(path)!r} holds a {module or 'unknown'} policy, not PPO or SAC")


def load_model(path: str | Path, env: Any = None, *, for_training: bool = False) -> Any:
    """Load a saved PPO or SAC model on the CPU, running no code from the file (`env` attaches
    an environment for training: `--resume`; `for_training` checks, without one, that the model
    could train on).

    ValueError, in one line, when the file is no model, needs something unpickled to load
    (naming the entry), or holds tensors that torch's weights-only loader refuses or that do not
    fit the network. The episode statistics (`ep_info_buffer`) and the last observations start
    empty, as on any reset; SB3 resets the env before training on anyway.
    """
    raw = read_model_file(path)  # read once: what is checked is what loads
    data = _data_json(raw, path)
    cls = algorithm_entry(_algorithm(data, path)).sb3_class()
    _check_numbers(data, path)
    saved = Saved(data, cls, str(path), training=for_training or env is not None)
    objects = {key: _safe_entry(key, value, saved) for key, value in data.items()}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = cls.load(io.BytesIO(raw), env=env, device="cpu", custom_objects=objects)
        except pickle.UnpicklingError:
            # torch's message advises weights_only=False: never for a file from elsewhere.
            raise ValueError(
                f"{str(path)!r}: its tensor files are not plain tensors (torch's weights-only "
                f"loader refused them; loading them otherwise could run code from the file)"
            ) from None
        except (
            RuntimeError, ValueError, KeyError, TypeError, AssertionError, EOFError,
            zipfile.BadZipFile,
        ) as err:  # fmt: skip
            raise ValueError(f"{str(path)!r} cannot be loaded: {_one_line(err)}") from None
    for warning in caught:  # the load went through: its warnings are the user's to see
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    _check_finite_parameters(model, path)
    return model


def _check_numbers(data: dict[str, Any], path: str | Path) -> None:
    """ValueError unless every number of the data's top level is finite and its gamma (which
    SB3 never checks) a discount factor in (0, 1]: JSON from elsewhere may say NaN."""
    for key, value in data.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{str(path)!r}: its {key} is {value}: refused")
    gamma = data.get("gamma", 1.0)
    if isinstance(gamma, bool) or not isinstance(gamma, int | float) or not 0.0 < gamma <= 1.0:
        raise ValueError(f"{str(path)!r}: its gamma must lie in (0, 1], got {gamma!r}: refused")


def _check_finite_parameters(model: Any, path: str | Path) -> None:
    """ValueError naming the first tensor of the policy's that is not finite everywhere (a
    network with a NaN acts NaN, and trains on into NaN)."""
    import torch

    for name, tensor in model.policy.state_dict().items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"{str(path)!r}: its tensor {name!r} is not finite: refused")


@dataclass(frozen=True)
class Saved:
    """What the rebuilders of pickled entries know about the model being loaded."""

    data: dict[str, Any]
    """The zip's data JSON."""
    cls: type
    """PPO or SAC."""
    path: str
    """The file, for messages."""
    training: bool
    """Whether the model will train on (`--resume`), or only act."""


def _one_line(err: BaseException, limit: int = 300) -> str:
    """An error's message on one line, cut at `limit` characters (state-dict errors list every
    mismatched tensor)."""
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _safe_entry(key: str, value: Any, saved: Saved) -> Any:
    """What `cls.load` gets for the data entry `key` instead of unpickling anything."""
    if key == "env":
        # SB3 never saves the env; a string here would go to gymnasium.make, which imports the
        # module an id names.
        raise ValueError(f"{saved.path!r} carries an 'env' entry, which SB3 never saves: refused")
    if not (isinstance(value, dict) and SERIALIZED in value):
        return value  # plain JSON: numbers, strings, lists, dicts; no code
    rebuild = REBUILDERS.get(key)
    if rebuild is None:
        raise ValueError(
            f"{saved.path!r} needs its entry {key!r} (a {value.get(':type:', 'pickled object')}) "
            f"unpickled to load, which could run code from the file: refused"
        )
    return rebuild(value, saved)


def _policy_class(value: dict[str, Any], saved: Saved) -> type:
    policy = saved.cls.policy_aliases["MlpPolicy"]
    if value.get("__module__") != policy.__module__:
        raise ValueError(
            f"{saved.path!r}: its policy_class is from {value.get('__module__')!r}, not SB3's "
            f"{saved.cls.__name__} MlpPolicy ({policy.__module__}): refused"
        )
    return policy


def _policy_kwarg_classes() -> dict[str, type]:
    """The classes a saved `policy_kwargs` may name, by the `str(cls)` SB3 writes beside the
    pickle: the project's features extractor and torch's usual activations."""
    from torch import nn  # lazily: torch, only where a model loads

    from training.features import CornerFeatures

    classes = [CornerFeatures, nn.ReLU, nn.Tanh, nn.ELU, nn.LeakyReLU, nn.SiLU, nn.GELU]
    return {str(c): c for c in classes}


def _policy_kwargs(value: dict[str, Any], saved: Saved) -> dict[str, Any]:
    """The policy's keyword arguments from the readable copy SB3 writes beside the pickle: its
    JSON values as they are, and classes by name from `_policy_kwarg_classes`."""
    classes = _policy_kwarg_classes()
    kwargs = {}
    for name, item in value.items():
        if name in (":type:", SERIALIZED):
            continue
        if isinstance(item, str):
            # A string here is the str() of a value that was no JSON, most often a class.
            if item not in classes:
                raise ValueError(
                    f"{saved.path!r}: its policy_kwargs[{name!r}] is {item}, which only "
                    f"unpickling could restore: refused"
                )
            item = classes[item]
        kwargs[name] = item
    return kwargs


def _space(
    expected: gymnasium.spaces.Box, name: str, value: dict[str, Any], saved: Saved
) -> gymnasium.spaces.Box:
    """`expected`, once the readable fields SB3 saved with the pickled space agree with it."""
    shape = value.get("_shape", value.get("shape"))
    if shape is not None and tuple(shape) != expected.shape:
        raise ValueError(
            f"{saved.path!r}: its {name} has shape {tuple(shape)}, the game's {expected.shape}"
        )
    for bound in ("low", "high"):
        text = value.get(bound)
        if text is None:
            continue
        try:
            numbers = np.array(str(text).strip("[]").split(), dtype=np.float64)
        except ValueError:
            raise ValueError(f"{saved.path!r}: its {name}.{bound} {text!r} is no array") from None
        want = getattr(expected, bound).astype(np.float64)
        if numbers.shape != want.shape or not np.allclose(numbers, want, rtol=1e-6, atol=1e-6):
            raise ValueError(
                f"{saved.path!r}: its {name}.{bound} is {' '.join(str(text).split())}, this "
                f"model's game has {want.round(7).tolist()}"
            )
    return expected


def _game_spaces(data: dict[str, Any]) -> tuple[gymnasium.spaces.Box, gymnasium.spaces.Box]:
    """New copies of the observation and action spaces of the game as the saved model played it:
    the single-agent env, in the canonical frame and followed by the game's parameters where
    its metadata says so (the spaces do not depend on the parameters' values), its heading
    actions in the box it records (`training.layers.wrappers.heading_space`)."""
    meta = model_metadata(data)
    role = meta.get("role") if meta.get("role") in ("pursuer", "evader") else "pursuer"
    observation, action = _played_spaces(
        role,
        meta.get("canonical_frame") is True,
        meta.get(SEES_GAME) is True,
        saved_heading_bound(meta) if meta.get("heading_actions") is True else 1.0,
    )
    # Copies: a model seeds its action space, which must not seed another model's.
    return (
        gymnasium.spaces.Box(observation.low, observation.high, dtype=observation.dtype),
        gymnasium.spaces.Box(action.low, action.high, dtype=action.dtype),
    )


@functools.cache
def _played_spaces(
    role: str, canonical: bool, sees_game: bool = False, heading_bound: float = 1.0
) -> tuple[gymnasium.spaces.Box, gymnasium.spaces.Box]:
    env: gymnasium.Env = SingleAgentEnv(role, lambda observation: np.zeros(2, np.float32))
    if canonical:
        env = CanonicalFrame(env)
    if heading_bound != 1.0:
        env = HeadingActions(env, heading_bound)
    # The game's parameters after the observation (`training.layers.game_randomisation`).
    if sees_game:
        return game_observation_space(env.observation_space), env.action_space
    return env.observation_space, env.action_space


def _observation_space(value: dict[str, Any], saved: Saved) -> gymnasium.spaces.Box:
    return _space(_game_spaces(saved.data)[0], "observation_space", value, saved)


def _action_space(value: dict[str, Any], saved: Saved) -> gymnasium.spaces.Box:
    space = _space(_game_spaces(saved.data)[1], "action_space", value, saved)
    seed = saved.data.get("seed")
    if isinstance(seed, int) and not isinstance(seed, bool):
        # SAC samples its first actions from this space: seeded as SB3 seeds it, from the model's
        # seed, so that a resumed run is the same every time.
        space.seed(seed)
    return space


def _schedule(name: str, placeholder: float | None) -> Callable[[dict[str, Any], Saved], Any]:
    """A rebuilder of the hyperparameter `name`, a schedule over training progress: the constant
    its readable copy states; else, for a model that only acts (which never reads it),
    `placeholder`; a model to train on is refused."""

    def rebuild(value: dict[str, Any], saved: Saved) -> float | None:
        constant = _constant(str(value.get("value_schedule", "")))
        if constant is not None:
            return constant  # SB3's _setup_model makes a number a FloatSchedule again
        if not saved.training:
            return placeholder
        raise ValueError(
            f"{saved.path!r}: its {name} is no constant schedule, which only unpickling could "
            f"restore, and training on needs it: refused"
        )

    return rebuild


def _constant(text: str) -> float | None:
    """The finite value of a schedule SB3 printed as `ConstantSchedule(val=...)`, else None."""
    match = CONSTANT_SCHEDULE.fullmatch(text)
    try:
        value = float(match.group(1)) if match else math.nan
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _lr_schedule(value: dict[str, Any], saved: Saved) -> Any:
    from stable_baselines3.common.utils import FloatSchedule  # lazily: torch

    # SB3's _setup_model rebuilds lr_schedule from learning_rate (rebuilt first if pickled).
    rate = saved.data.get("learning_rate")
    if isinstance(rate, dict):
        rate = REBUILDERS["learning_rate"](rate, saved)
    if isinstance(rate, bool) or not isinstance(rate, int | float):
        raise ValueError(f"{saved.path!r}: its learning_rate {rate!r} is no number: refused")
    return FloatSchedule(float(rate))


def _nothing(value: dict[str, Any], saved: Saved) -> None:
    # The last observations: SB3 resets the env before it trains on (and never needs them to act).
    return None


def _episode_buffer(value: dict[str, Any], saved: Saved) -> deque:
    window = saved.data.get("_stats_window_size")
    return deque(maxlen=window if isinstance(window, int) and window > 0 else 100)


def _buffer_class(attribute: str) -> Callable[[dict[str, Any], Saved], type]:
    """A rebuilder of a buffer class entry as SB3's own `buffers.<attribute>`."""

    def rebuild(value: dict[str, Any], saved: Saved) -> type:
        from stable_baselines3.common import buffers  # lazily: torch

        buffer = getattr(buffers, attribute)
        if value.get("__module__") != buffer.__module__:
            raise ValueError(
                f"{saved.path!r}: its buffer class is from {value.get('__module__')!r}, not "
                f"SB3's {attribute}: refused"
            )
        return buffer

    return rebuild


def _train_freq(value: dict[str, Any], saved: Saved) -> Any:
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit  # torch

    # The pickle alone holds the frequency. Every SAC model of this project trains every step
    # (SAC's default; AlgoArgs has no train_freq), so that is what a resumed one keeps doing.
    return TrainFreq(1, TrainFrequencyUnit.STEP)


# How each pickled entry that SB3 writes for PPO and SAC is rebuilt without unpickling it.
REBUILDERS: dict[str, Callable[[dict[str, Any], Saved], Any]] = {
    "policy_class": _policy_class,
    "policy_kwargs": _policy_kwargs,
    "observation_space": _observation_space,
    "action_space": _action_space,
    "learning_rate": _schedule("learning_rate", 0.0),
    "lr_schedule": _lr_schedule,
    "clip_range": _schedule("clip_range", 0.0),
    "clip_range_vf": _schedule("clip_range_vf", None),
    "_last_obs": _nothing,
    "_last_episode_starts": _nothing,
    "_last_original_obs": _nothing,
    "ep_info_buffer": _episode_buffer,
    "ep_success_buffer": _episode_buffer,
    "rollout_buffer_class": _buffer_class("RolloutBuffer"),
    "replay_buffer_class": _buffer_class("ReplayBuffer"),
    "train_freq": _train_freq,
}
