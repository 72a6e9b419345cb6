"""RLlib-trained modules as players, loaded without RLlib and without unpickling anything.

An RLlib checkpoint is a folder of pickles (the module's state, the algorithm's config, the
connectors), so loading one would run code from the file. `training.rllib.self_play` therefore
also exports every module it trains in a form that is data only: `<name>.rllib.json`, what the
network looks like (its role, the layers of its policy path and their activations), beside
`<name>.pt`, the tensors of those layers, saved with `torch.save` and loaded here with
`weights_only=True`. `RLlibPlayer` rebuilds the policy path in plain torch and acts as RLlib's
env runners do in inference: the action is the mean of the diagonal Gaussian the module outputs,
clipped to the action space [-1, 1] (`NormalizeAndClipActions`, an identity rescale for that box).

A spec naming such a file (`path/to/evader.rllib.json`) is a player like a scripted name or an SB3
`.zip` (`training.players.registry.make_player`), so `training.evaluation.evaluate` and
`training.evaluation.score_cards` score RLlib-trained players exactly as SB3 ones."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike

from corner_env.rules import OBSERVATION_SIZE
from training.files import read_json, write_atomically, write_text_atomically
from training.players.specs import RLLIB_SUFFIX, is_rllib_spec
from training.sb3.model_files import check_zip_members, read_model_file

FORMAT = 1  # version of the exported layout, checked on load
OBS_DIM = OBSERVATION_SIZE  # the game's observation (corner_env.rules' table)
ACTION_DIM = 2
ACTIVATIONS = ("tanh", "relu", "linear")
MODULE_PREFIX = "module/"  # the .pt's keys of the whole module's state, beside the layers'


def weights_path(path: str | Path) -> Path:
    """The tensor file beside the description file `path` (`x.rllib.json` -> `x.pt`)."""
    path = Path(path)
    return path.with_name(path.name[: -len(RLLIB_SUFFIX)] + ".pt")


def policy_layers(module: torch.nn.Module) -> list[tuple[torch.nn.Linear, str]]:
    """The policy path of an RLlib PPO torch module (its actor encoder, then its pi head), as
    (linear layer, activation after it) in order; ValueError for a layer it does not know."""
    encoder = module.encoder  # type: ignore[attr-defined]
    # With vf_share_layers (RLlib's default) one encoder feeds both heads; else the actor's own.
    actor = encoder.actor_encoder if hasattr(encoder, "actor_encoder") else encoder.encoder
    stack = [*actor.net.mlp, *module.pi.net.mlp]  # type: ignore[attr-defined]
    layers: list[tuple[torch.nn.Linear, str]] = []
    for part in stack:
        if isinstance(part, torch.nn.Linear):
            layers.append((part, "linear"))
        elif isinstance(part, torch.nn.Tanh | torch.nn.ReLU) and layers:
            layers[-1] = (layers[-1][0], "tanh" if isinstance(part, torch.nn.Tanh) else "relu")
        else:
            raise ValueError(f"cannot export a policy with a {type(part).__name__} layer")
    return layers


def export_module(
    module: torch.nn.Module, path: str | Path, role: str, extra: dict[str, Any] | None = None
) -> Path:
    """Write `module`'s policy path to `path` (ending in .rllib.json) and its tensors beside it;
    returns `path`. `extra` facts (steps trained, the game) go into the JSON."""
    path = Path(path)
    if not is_rllib_spec(str(path)):
        raise ValueError(f"path must end in {RLLIB_SUFFIX}, got {str(path)!r}")
    layers = policy_layers(module)
    tensors: dict[str, torch.Tensor] = {}
    for k, (linear, _) in enumerate(layers):
        tensors[f"{k}.weight"] = linear.weight.detach().cpu().clone()
        tensors[f"{k}.bias"] = linear.bias.detach().cpu().clone()
    # The whole module too (value head included), for `--resume`; players read the layers only.
    for key, value in module.state_dict().items():
        tensors[f"{MODULE_PREFIX}{key}"] = value.detach().cpu().clone()
    path.parent.mkdir(parents=True, exist_ok=True)
    # Whole files or none (a full disk, a Ctrl-C): the tensors first, then the JSON naming them.
    write_atomically(weights_path(path), lambda temporary: torch.save(tensors, temporary))
    record = {
        "format": FORMAT,
        "role": role,
        "activations": [activation for _, activation in layers],
        **(extra or {}),
    }
    write_text_atomically(path, json.dumps(record, indent=1))
    return path


def read_export(path: str | Path) -> tuple[dict[str, Any], list[tuple[torch.Tensor, ...]]]:
    """The description and the (weight, bias) of every layer of the export at `path`, checked:
    ValueError, in one line, where the files are missing, not this layout, or do not fit."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no exported RLlib module at {str(path)!r}")
    record = read_json(path, f"exported RLlib module {str(path)!r}")
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} is not an exported RLlib module (format {FORMAT})")
    activations = record.get("activations")
    if (
        not isinstance(activations, list)
        or not activations
        or any(a not in ACTIVATIONS for a in activations)
    ):
        raise ValueError(f"{str(path)!r}: activations must be a list of {ACTIVATIONS}")
    tensors = _load_tensors(weights_path(path))
    layers = [
        (tensors.get(f"{k}.weight"), tensors.get(f"{k}.bias")) for k in range(len(activations))
    ]
    _check_shapes(layers, path)
    return record, layers


def _load_tensors(path: Path) -> dict[str, torch.Tensor]:
    raw = _read_tensor_file(path)
    try:
        tensors = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as err:  # weights_only refuses anything but tensors: say so in one line
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{str(path)!r} cannot be loaded weights-only: {message}") from None
    if not isinstance(tensors, dict) or not all(
        isinstance(v, torch.Tensor) for v in tensors.values()
    ):
        raise ValueError(f"{str(path)!r} is not a dictionary of tensors")
    for key, tensor in tensors.items():
        _check_tensor(key, tensor, path)
    return tensors


def _read_tensor_file(path: Path) -> bytes:
    """The bytes of the tensor file `path`, bounded as a model zip is (`training.sb3.model_files`):
    on disk, and inflated where it is a zip (torch's format since 1.6)."""
    raw = read_model_file(path, "{path} cannot be loaded weights-only: no such file")
    if zipfile.is_zipfile(io.BytesIO(raw)):
        check_zip_members(raw, path)
    return raw


def _check_tensor(key: str, tensor: torch.Tensor, path: Path) -> None:
    """ValueError unless `tensor` is a float32 CPU tensor that owns the memory its shape says:
    an expanded view (stride 0) of a small storage could claim a layer of any width, and the
    player's matrix products would then take hours and gigabytes; another dtype would fail at
    the first action rather than here."""
    if tensor.is_meta or tensor.device.type != "cpu":
        raise ValueError(f"{str(path)!r}: tensor {key!r} holds no data on the CPU: refused")
    if tensor.dtype != torch.float32:
        raise ValueError(f"{str(path)!r}: tensor {key!r} is {tensor.dtype}, not float32: refused")
    needed = (tensor.storage_offset() + tensor.numel()) * tensor.element_size()
    if not tensor.is_contiguous() or tensor.untyped_storage().nbytes() < needed:
        raise ValueError(
            f"{str(path)!r}: tensor {key!r} of shape {tuple(tensor.shape)} is a view of a "
            f"smaller storage ({tensor.untyped_storage().nbytes()} bytes), not its own data: "
            f"refused"
        )


def module_state(path: str | Path) -> dict[str, torch.Tensor]:
    """The whole module's state (`state_dict`) saved with the export at `path`, to go on
    training from (`--resume`); read weights-only, as the player's layers are."""
    read_export(path)  # the same checks as for a player first
    tensors = _load_tensors(weights_path(path))
    n = len(MODULE_PREFIX)
    return {k[n:]: v for k, v in tensors.items() if k.startswith(MODULE_PREFIX)}


def _check_shapes(layers: Sequence[tuple[Any, Any]], path: Path) -> None:
    width = OBS_DIM
    for k, (weight, bias) in enumerate(layers):
        if not (isinstance(weight, torch.Tensor) and isinstance(bias, torch.Tensor)):
            raise ValueError(f"{str(path)!r}: layer {k} has no weight and bias tensors")
        if weight.ndim != 2 or weight.shape[1] != width or bias.shape != (weight.shape[0],):
            raise ValueError(f"{str(path)!r}: layer {k}'s tensors do not fit a {width}-wide input")
        width = weight.shape[0]
    # A diagonal Gaussian: a mean and a log standard deviation per action component.
    if width != 2 * ACTION_DIM:
        raise ValueError(f"{str(path)!r}: the last layer must give {2 * ACTION_DIM} numbers")


class RLlibPlayer:
    """An exported RLlib module as a player: `act(observation)` is its deterministic action."""

    def __init__(self, path: str | Path, role: str | None = None) -> None:
        self.path = Path(path)
        record, layers = read_export(self.path)
        saved_role = record.get("role")
        if role is not None and saved_role != role:
            raise ValueError(f"{str(self.path)!r} was trained as the {saved_role}, not the {role}")
        self.role = saved_role
        self.record = record
        self._layers = list(zip(layers, record["activations"], strict=True))

    def reset(self) -> None:
        """Nothing to forget: the policy is a function of the observation."""

    def act(self, observation: ArrayLike) -> np.ndarray:
        x = torch.as_tensor(np.asarray(observation, np.float32))
        with torch.no_grad():
            for (weight, bias), activation in self._layers:
                x = _activate(weight @ x + bias, activation)
        mean = x[:ACTION_DIM].numpy()
        if not np.all(np.isfinite(mean)):
            raise ValueError(f"{str(self.path)!r} gave a non-finite action {mean}")
        return np.clip(mean, -1.0, 1.0).astype(np.float32)

    def actions(self, observations: ArrayLike) -> np.ndarray:
        """`act` of every row of `observations` ((N, 10)), in one pass of the network for all
        (the batched engine's opponents: `training.players.batched_player`). A matrix product of
        N rows is not N one-row products in float32: the actions agree with `act`'s to a few
        float32 steps, not bit for bit."""
        x = torch.as_tensor(np.asarray(observations, np.float32))
        if x.ndim != 2 or x.shape[1] != OBS_DIM:
            raise ValueError(f"observations must have shape (N, {OBS_DIM}), got {tuple(x.shape)}")
        with torch.no_grad():
            for (weight, bias), activation in self._layers:
                x = _activate(x @ weight.T + bias, activation)
        means = x[:, :ACTION_DIM].numpy()
        finite = np.isfinite(means).all(axis=1)
        if not finite.all():
            game = int(np.flatnonzero(~finite)[0])
            raise ValueError(
                f"{str(self.path)!r} gave a non-finite action {means[game]} in game {game}"
            )
        return np.clip(means, -1.0, 1.0).astype(np.float32)

    def __call__(self, observation: ArrayLike) -> np.ndarray:
        return self.act(observation)


def _activate(x: torch.Tensor, activation: str) -> torch.Tensor:
    """The layer's activation (one of ACTIVATIONS) applied to its output `x`."""
    x = torch.tanh(x) if activation == "tanh" else x
    return torch.relu(x) if activation == "relu" else x
