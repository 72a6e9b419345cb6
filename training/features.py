"""Corner-centred features for the learners' networks: `CornerFeatures`.

The observation gives the four positions of the game (both agents now and at the start) in
Cartesian coordinates divided by the arena's half-width, so the ones that matter, near the corner,
are small numbers. What the optimal players do is simple in polar terms about the corner: the
evader runs straight at the corner (heading -e / |e|) or at the touching point of the last bar
(its start's polar angle plus asin(v_e t_f* / R_e)); the pursuer keeps its polar angle ahead of a
rotating bar. An MLP on the raw numbers has to build these directions out of small inputs: a PPO
evader still aimed 10 to 25 degrees off the corner after 1.3 M steps. This extractor hands the
network each position's unit direction from the corner and its distance as well, computed inside
the policy, so the env's observation and every player stay as they are. It holds no parameters;
a saved model carries it by name (SB3 pickles the class), so loading one needs only this module.
"""

from __future__ import annotations

import gymnasium
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from corner_env.rules import OBSERVATION_SIZE
from training.layers.game_randomisation import GAME_PARAMETERS

POSITIONS = 4  # pursuer, evader, pursuer start, evader start: entries 0-7 of the observation
# Distances (in observation units) below which a direction is taken as undefined (zero vector):
# an agent on the corner, to float32 precision.
MIN_DISTANCE = 1e-6


class CornerFeatures(BaseFeaturesExtractor):
    """The raw observation, then for each of its four positions (cos, sin, distance) about the
    corner: 10 + 12 = 22 features (25 with the game's parameters of
    `training.layers.game_randomisation`, which follow the game's 10 numbers and pass through as
    they are)."""

    def __init__(self, observation_space: gymnasium.spaces.Box) -> None:
        if observation_space.shape not in (
            (OBSERVATION_SIZE,),
            (OBSERVATION_SIZE + GAME_PARAMETERS,),
        ):
            raise ValueError(
                f"CornerFeatures needs the game's ({OBSERVATION_SIZE},) observation, or "
                f"({OBSERVATION_SIZE + GAME_PARAMETERS},) with the game's "
                f"parameters, got {observation_space.shape}"
            )
        size = observation_space.shape[0]
        super().__init__(observation_space, features_dim=size + 3 * POSITIONS)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        xy = observations[:, : 2 * POSITIONS].reshape(-1, POSITIONS, 2)
        distance = torch.linalg.vector_norm(xy, dim=-1, keepdim=True)
        direction = xy / distance.clamp_min(MIN_DISTANCE)
        polar = torch.cat([direction, distance], dim=-1).reshape(-1, 3 * POSITIONS)
        return torch.cat([observations, polar], dim=-1)
