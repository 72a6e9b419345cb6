"""Train a pursuer against a chosen evader or a pool (scripted evaders and saved learned ones).

    python -m training.train_pursuer --total-timesteps 2000000 --winnable-starts

The pursuer's reward is its tracking time (and the rest of the horizon on entering S*). Each
episode draws one evader of the pool. The evaluation plays the learner against every evader of
`--eval-evader` from fixed starts and logs the worst ratio to t_f* per start
(`eval/tracking_ratio_min`): the analytic pursuer's is >= 1, see `training.evaluation.evaluate`.

By default the pursuer picks a heading at top speed, plays every game in the canonical frame (its
mirror image when it starts above the corner, `CanonicalFrame`) and gets its reward shaped by the
game's value, the tracking time it can still guarantee (`VecValueShaping`): the setup of the
measured pursuer of the results page (docs/results.md); `--no-heading-actions` and the like
switch them off.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated

import tyro

from training.args import AlgoArgs, GameArgs, RunArgs, pursuer_run_args
from training.cli import parse
from training.players.registry import DEFAULT_EVADERS, check_spec

if TYPE_CHECKING:
    from training.sb3.loop import TrainResult


@dataclass
class TrainPursuerArgs:
    """Train a pursuer (PPO or SAC) against one evader or a pool of evaders."""

    evader: tuple[str, ...] = DEFAULT_EVADERS
    """Evaders, one drawn per episode: plan_aware, shadow_seeking, corner_rush, random, or saved
    evader models (.zip)."""
    eval_evader: tuple[str, ...] = DEFAULT_EVADERS
    """Evaders the periodic evaluation plays; its ratios are the worst over them per start."""
    run: Annotated[RunArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=pursuer_run_args)
    algo: Annotated[AlgoArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=AlgoArgs)
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        for name in ("evader", "eval_evader"):
            specs = getattr(self, name)
            if not specs:
                raise ValueError(f"{name} needs at least one evader")
            for spec in specs:
                check_spec(spec, "evader")
        self.game.check_players(
            {
                "evader": self.evader,
                "eval_evader": self.eval_evader,
                "imitate": [self.run.imitation.imitate],
            }
        )
        self.run.validate("pursuer")
        self.algo.validate()


def main(argv: Sequence[str] | None = None) -> TrainResult:
    args = parse(TrainPursuerArgs, argv, __doc__)
    # SB3 and torch load only once the arguments are good, so a mistake is told at once.
    from training.sb3.loop import train

    result = train(
        "pursuer",
        args.evader,
        args.game,
        args.algo,
        args.run,
        experiment="pursuer",
        args=args,
        eval_opponents=args.eval_evader,
    )
    print(f"saved {result.model_path} after {result.timesteps} steps")
    return result


if __name__ == "__main__":
    main()
