"""Train an evader against the analytic pursuer (open loop or feedback) or any pursuer pool.

    python -m training.train_evader --total-timesteps 1500000 --winnable-starts \\
        --winnable-terminals bar --eval-every 50000 --eval-episodes 60

The evader's reward is minus the time it stays in sight, so the learner looks for the quickest way
out of view. Against the open-loop analytic pursuer nothing beats t_f*: the run's `eval.csv` and
TensorBoard's `eval/tracking_ratio_mean` say how close it gets (1.0 is the best possible; see
`training.evaluation.evaluate`). By default the evader picks only a heading and always runs at top
speed, as its optimal play does, and its reward is shaped with the game's value
(`VecValueShaping`: the optimal policies stay the same, but the signal is dense).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated

import tyro

from training.args import WIDE_HEADING_BOUND, AlgoArgs, GameArgs, LayerArgs, RunArgs
from training.cli import parse
from training.players.registry import check_spec

if TYPE_CHECKING:
    from training.sb3.loop import TrainResult


@dataclass
class TrainEvaderArgs:
    """Train an evader (PPO or SAC) against one pursuer or a pool of pursuers."""

    pursuer: tuple[str, ...] = ("analytic",)
    """Pursuers, one drawn per episode: analytic (open loop), analytic_feedback, star_seeking, or
    saved pursuer models (.zip)."""
    run: Annotated[RunArgs, tyro.conf.OmitArgPrefixes] = field(
        default_factory=lambda: RunArgs(
            layers=LayerArgs(
                heading_actions=True, value_shaping=True, heading_bound=WIDE_HEADING_BOUND
            )
        )
    )
    algo: Annotated[AlgoArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=AlgoArgs)
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        if not self.pursuer:
            raise ValueError("pursuer needs at least one pursuer")
        for spec in self.pursuer:
            check_spec(spec, "pursuer")
        self.game.check_players({"pursuer": self.pursuer, "imitate": [self.run.imitation.imitate]})
        self.run.validate("evader")
        self.algo.validate()


def main(argv: Sequence[str] | None = None) -> TrainResult:
    args = parse(TrainEvaderArgs, argv, __doc__)
    # SB3 and torch load only once the arguments are good, so a mistake is told at once.
    from training.sb3.loop import train

    result = train(
        "evader", args.pursuer, args.game, args.algo, args.run, experiment="evader", args=args
    )
    print(f"saved {result.model_path} after {result.timesteps} steps")
    return result


if __name__ == "__main__":
    main()
