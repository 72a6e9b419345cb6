"""Self-play: the evader and the pursuer train in alternating rounds against each other's snapshots.

    python -m training.self_play --rounds 4 --steps-per-round 200000 --winnable-starts

Round k trains the evader against a pool of the pursuer's latest `--snapshots` saved models (and
the scripted `--scripted-pursuer`s), then the pursuer against the evader's latest snapshots,
including the one just trained (and the `--scripted-evader`s). Each side continues from its own
previous round. Round 0's evader meets only the scripted pursuers. Everything goes into one run
folder: `round_<k>_<role>/` per training (the layout of `training.sb3.loop`) and `rounds.json`, the
ratios to t_f* of each round's models (evader against the open-loop analytic pursuer, pursuer's
worst over the evader suite plus the latest learned evader).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any

import tyro

from corner_env import Role, other_role
from training.args import (
    WIDE_HEADING_BOUND,
    AlgoArgs,
    GameArgs,
    RunArgs,
    check_heading_bound,
    pursuer_run_args,
)
from training.cli import parse
from training.evaluation.evaluate import cell, draw_starts, evaluate, write_json
from training.players.registry import DEFAULT_EVADERS, check_spec
from training.runs import new_run_dir, save_config

ROLES: tuple[Role, Role] = ("evader", "pursuer")  # the order of a round


@dataclass
class SelfPlayRunArgs(RunArgs):
    """Bookkeeping shared by the training scripts, less what self_play sets per round itself (so
    `--help` offers neither): the steps to train to and the model to go on from."""

    total_timesteps: tyro.conf.Suppress[int] = RunArgs.total_timesteps
    resume: tyro.conf.Suppress[Path | None] = None


@dataclass
class SelfPlayArgs:
    """Alternate evader and pursuer training, each against the other's latest snapshots."""

    rounds: int = 3
    """Rounds; each trains the evader, then the pursuer."""
    steps_per_round: int = 100_000
    """Environment steps each side trains per round."""
    snapshots: int = 3
    """How many of the opponent's latest models make up its pool (the latest included)."""
    scripted_pursuer: tuple[str, ...] = ("analytic",)
    """Scripted pursuers always in the evader's pool (empty: none, from round 1 on)."""
    scripted_evader: tuple[str, ...] = DEFAULT_EVADERS
    """Scripted evaders always in the pursuer's pool (empty: none)."""
    final_episodes: int = 50
    """Starts of each round's closing evaluation (rounds.json)."""
    run: Annotated[SelfPlayRunArgs, tyro.conf.OmitArgPrefixes] = field(
        default_factory=lambda: SelfPlayRunArgs(layers=pursuer_run_args().layers)
    )
    """The pursuer's run options (`train_pursuer`'s defaults); the evader's rounds take them too,
    but for the evader's own heading and value shaping options below."""
    algo: Annotated[AlgoArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=AlgoArgs)
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)
    evader_heading_actions: bool = True
    """The evader picks headings at top speed (`HeadingActions`); the pursuer does so with the
    option --heading-actions."""
    evader_heading_bound: float = WIDE_HEADING_BOUND
    """Half-width of the evader's heading action box, as train_evader's --heading-bound (whose
    default this is, by measurement); the pursuer's is --heading-bound."""
    evader_value_shaping: bool = True
    """The evader's rewards are shaped with the game's value (`VecValueShaping`), as in
    train_evader; the pursuer's are with the option --value-shaping."""

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        for name in ("rounds", "steps_per_round", "snapshots", "final_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}")
        if not self.scripted_pursuer:
            raise ValueError("scripted_pursuer needs at least one pursuer for round 0's evader")
        for spec in self.scripted_pursuer:
            check_spec(spec, "pursuer")
        for spec in self.scripted_evader:
            check_spec(spec, "evader")
        if self.run.resume is not None:
            raise ValueError("resume is not supported by self_play; resume a round's script")
        self.game.check_players(
            {
                "scripted_pursuer": self.scripted_pursuer,
                "scripted_evader": self.scripted_evader,
                "imitate": [self.run.imitation.imitate],
                "each round's closing evaluation": ["analytic", *DEFAULT_EVADERS],
            }
        )
        self.run.validate()
        check_heading_bound(self.evader_heading_bound, "evader_heading_bound")
        self.algo.validate()


def _round_eval(args: SelfPlayArgs, evader: Path, pursuer: Path, seed: int) -> dict[str, Any]:
    config = args.game.config()
    starts = draw_starts(config, args.final_episodes, seed, args.game.start_rule())
    vs_analytic = evaluate("analytic", [str(evader)], config, starts, seed=seed)
    suite = [*DEFAULT_EVADERS, str(evader)]
    vs_suite = evaluate(str(pursuer), suite, config, starts, seed=seed)
    return {
        "evader_vs_analytic": vs_analytic["summary"][str(evader)],
        "pursuer_vs_suite": vs_suite["summary"]["suite"],
    }


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = parse(SelfPlayArgs, argv, __doc__)
    # SB3 and torch load only once the arguments are good, so a mistake is told at once.
    from training.sb3.loop import EVAL_SEED_OFFSET, train

    root = new_run_dir(args.run.runs_dir, args.run.experiment or "selfplay", args.run.seed)
    save_config(root, args)
    models: dict[Role, list[Path]] = {"evader": [], "pursuer": []}
    rounds = []
    for k in range(args.rounds):
        for role in ROLES:
            opponent_role = other_role(role)
            scripted = args.scripted_pursuer if role == "evader" else args.scripted_evader
            learned = [str(p) for p in models[opponent_role][-args.snapshots :]]
            opponents = [*scripted, *learned]
            previous = models[role][-1] if models[role] else None
            evader = role == "evader"
            run = replace(
                args.run,
                seed=args.run.seed + k,
                resume=previous,
                total_timesteps=(k + 1) * args.steps_per_round,
            )
            if evader:
                run.layers = replace(
                    run.layers,
                    heading_actions=args.evader_heading_actions,
                    heading_bound=args.evader_heading_bound,
                    value_shaping=args.evader_value_shaping,
                )
            run_dir = root / f"round_{k}_{role}"
            run_dir.mkdir()
            result = train(
                role,
                opponents,
                args.game,
                args.algo,
                run,
                experiment="selfplay",
                args=args,
                run_dir=run_dir,
                eval_opponents=opponents if role == "pursuer" else scripted,
            )
            models[role].append(result.model_path)
        figures = _round_eval(
            args, models["evader"][-1], models["pursuer"][-1], args.run.seed + EVAL_SEED_OFFSET
        )
        rounds.append(
            {"round": k, **{f"{r}_model": str(m[-1]) for r, m in models.items()}, **figures}
        )
        write_json(rounds, root / "rounds.json")
        e, p = figures["evader_vs_analytic"], figures["pursuer_vs_suite"]
        print(
            f"round {k}: evader vs the open-loop analytic pursuer: escape rate "
            f"{cell(e['escape_rate'], 0)}, median ratio {cell(e['median_ratio'], 0)}, mean "
            f"{cell(e['mean_ratio'], 0)}; pursuer's worst ratio over the suite "
            f"{cell(p['min_ratio'], 0)}, >= 0.9 on {cell(p['share_at_least_0_9'], 0)} of the "
            f"starts (all in {root / 'rounds.json'})"
        )
    return {"run_dir": root, "rounds": rounds}


if __name__ == "__main__":
    main()
