"""The training loop the scripts share: build or resume a model, evaluate, checkpoint, save.

A run folder (`runs/<experiment>__<seed>__<timestamp>/`) holds `config.json` (the arguments and
what the run learned against), `tb/` (TensorBoard: SB3's `rollout/`, `train/` scalars and this
module's `eval/`), `eval.csv` (the same evaluations as a table, each also printed as a line),
`checkpoints/<algo>_<steps>_steps.zip` and, at the end, `model.zip`, each written whole or not at
all (a temporary file renamed: a full disk leaves no truncated checkpoint, and the run ends with
one line). Ctrl-C saves `checkpoints/<algo>_<steps>_steps.zip` first and exits with status 130;
`--resume` that file to go on. A Ctrl-C before training began (workers starting, the model
loading) exits with status 2 and writes nothing. A resumed SAC starts with an empty replay
buffer: SB3 stores buffers as pickles, and the project loads no pickle from a file.
"""

from __future__ import annotations

import csv
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

from corner_env import Role
from training.args import AlgoArgs, GameArgs, RunArgs, check_evaluation
from training.cli import fail
from training.evaluation.evaluate import draw_starts, evaluate, suite_results, summarize
from training.files import WriteError, read_json, write_atomically
from training.layers.game_randomisation import SEES_GAME, sees_game
from training.layers.vec_envs import make_vec_env
from training.players.model_players import GameSeeingPlayer, PolicyPlayer
from training.runs import check_experiment, new_run_dir, save_config, seed_everything
from training.sb3.algorithms import ALGORITHMS, algorithm_entry, algorithm_of
from training.sb3.imitation import CriticWarmup, imitate, set_action_noise
from training.sb3.model_files import (
    HEADING_BOUND_KEY,
    load_model,
    model_metadata,
    read_model_data,
    saved_heading_bound,
)

STARTUP_INTERRUPTED = "interrupted during start-up, before training began: nothing was written"
# Run options a resumed run takes from the run it continues, where the command line leaves them
# at their defaults: its name and how it is evaluated, so that its curves continue the old ones.
INHERITED_ON_RESUME = ("experiment", "eval_every", "eval_episodes")
EVAL_SEED_OFFSET = 10_000  # evaluation starts are drawn from seed + this, apart from training's
EVAL_FIELDS = (
    "timesteps",
    "mean_ratio",
    "median_ratio",
    "min_ratio",
    "max_ratio",
    "escape_rate",
    "rated",
    "wall_s",
)


class RatioEvalCallback(BaseCallback):
    """Every `eval_every` steps, play fixed seeded starts and log the ratios to t_f*.

    The learner plays deterministically against each of `opponents`; with several, the figures are
    the per-start worst for the learner (smallest ratio for a pursuer, largest for an evader).
    Logs `eval/tracking_ratio_mean`, `_median`, `_min`, `_max` and `eval/escape_rate` to
    TensorBoard and the same to `csv_path` (set before training starts: drawing the starts is
    part of a run's start-up, which comes before its folder exists).
    """

    def __init__(
        self,
        role: Role,
        opponents: Sequence[str],
        game: GameArgs,
        *,
        eval_every: int,
        episodes: int,
        seed: int,
        csv_path: Path | None = None,
    ) -> None:
        super().__init__()
        self.role = role
        self.opponents = tuple(opponents)
        self.config = game.config()
        self.starts = draw_starts(self.config, episodes, seed + EVAL_SEED_OFFSET, game.start_rule())
        self.eval_every = eval_every
        self.seed = seed
        self.csv_path = csv_path
        self._last = -1
        self._started = time.monotonic()
        self.history: list[dict[str, Any]] = []

    def _on_training_start(self) -> None:
        if self.csv_path is None:
            raise ValueError("RatioEvalCallback needs its csv_path before training starts")
        self._last = self.num_timesteps
        if not self.csv_path.exists():
            with self.csv_path.open("w", newline="") as f:
                csv.writer(f).writerow(EVAL_FIELDS)

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.eval_every:
            self._last = self.num_timesteps
            self.run_eval()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps != self._last:
            self.run_eval()

    def run_eval(self) -> dict[str, Any]:
        """Evaluate now, log and return the figures."""
        learner: Any = PolicyPlayer(self.model, self.config.corner_angle)
        if sees_game(getattr(self.model, "corner_tracking", None)):
            learner = GameSeeingPlayer(learner, self.config)
        if self.role == "pursuer":
            report = evaluate(
                "learner",
                self.opponents,
                self.config,
                self.starts,
                seed=self.seed,
                players={"learner": learner},
            )
            key = "suite" if len(self.opponents) > 1 else self.opponents[0]
            s = report["summary"][key]
        else:
            per_pursuer = {}
            for pursuer in self.opponents:
                r = evaluate(
                    pursuer,
                    ["learner"],
                    self.config,
                    self.starts,
                    seed=self.seed,
                    players={"learner": learner},
                )
                per_pursuer[pursuer] = r["episodes"]["learner"]
            # The evader's worst per start is its largest ratio.
            s = summarize(suite_results(per_pursuer, largest=True), self.config.horizon)
        row = {
            "timesteps": self.num_timesteps,
            "mean_ratio": s["mean_ratio"],
            "median_ratio": s["median_ratio"],
            "min_ratio": s["min_ratio"],
            "max_ratio": s["max_ratio"],
            "escape_rate": s["escape_rate"],
            "rated": s["rated"],
            "wall_s": round(time.monotonic() - self._started, 1),
        }
        for name in ("mean", "median", "min", "max"):
            if row[f"{name}_ratio"] is not None:
                self.logger.record(f"eval/tracking_ratio_{name}", row[f"{name}_ratio"])
        self.logger.record("eval/escape_rate", row["escape_rate"])
        self.logger.dump(self.num_timesteps)
        with self.csv_path.open("a", newline="") as f:
            csv.writer(f).writerow([row[k] for k in EVAL_FIELDS])
        self.history.append(row)
        print(evaluation_line(row), flush=True)
        return row


def evaluation_line(row: dict[str, Any]) -> str:
    """An evaluation's figures as the console shows them, one line."""

    def number(value: float | None) -> str:
        return "-" if value is None else f"{value:.3f}"

    return (
        f"eval at {row['timesteps']} steps: ratio mean {number(row['mean_ratio'])}, median "
        f"{number(row['median_ratio'])}, min {number(row['min_ratio'])}, max "
        f"{number(row['max_ratio'])}, escape rate {number(row['escape_rate'])} "
        f"({row['rated']} rated)"
    )


class AtomicCheckpointCallback(CheckpointCallback):
    """SB3's `CheckpointCallback` (models only) whose checkpoints are written whole or not at
    all (`save_model`): a full disk leaves no truncated `<algo>_<steps>_steps.zip`."""

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            save_model(self.model, Path(self._checkpoint_path(extension="zip")))
        return True


def save_model(model: Any, path: Path) -> None:
    """`model.save(path)` through a temporary file renamed to `path` once complete
    (`training.files.write_atomically`; WriteError, one line, where it cannot be written)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda temporary: model.save(str(temporary)))


@dataclass
class TrainResult:
    """Where a training run wrote its model, and how far it got."""

    run_dir: Path
    model_path: Path
    timesteps: int
    evaluations: list[dict[str, Any]]


def checkpoint_step(path: Path) -> int | None:
    """The step count in a checkpoint's name (`<algo>_<steps>_steps.zip`), if it has one."""
    match = re.search(r"_(\d+)_steps\.zip$", str(path))
    return int(match.group(1)) if match else None


def train(
    role: Role,
    opponents: Sequence[str],
    game: GameArgs,
    algo: AlgoArgs,
    run: RunArgs,
    *,
    experiment: str,
    args: Any,
    run_dir: Path | None = None,
    eval_opponents: Sequence[str] | None = None,
) -> TrainResult:
    """Train `role` against a pool of `opponents` (specs) and save the model in a new run folder.

    `args` (the script's dataclass) is saved as the run's config. Evaluations play against
    `eval_opponents` (default: `opponents`).
    """
    if run.imitation.imitate and not algorithm_entry(algo.algorithm).imitable:
        imitable = [name for name, entry in ALGORITHMS.items() if entry.imitable]
        fail(
            f"imitate fits a policy of {', '.join(imitable)}, not {algo.algorithm}: "
            f"give --algorithm {imitable[0]}"
        )
    if run.resume is not None:
        run = _resumed_run(run, run.resume)
    torch.set_num_threads(run.torch_threads)
    seed_everything(run.seed)
    heading_bound = run_heading_bound(run)
    # Start-up (workers, network) comes before the run folder, so that a Ctrl-C in it leaves
    # nothing behind.
    try:
        env = make_vec_env(
            role,
            opponents,
            game,
            n_envs=run.n_envs,
            seed=run.seed,
            vec_env=run.vec_env,
            heading_actions=run.layers.heading_actions,
            canonical_frame=run.layers.canonical_frame,
            shaping_gamma=algo.gamma if run.layers.value_shaping else None,
            game_draw=run.curriculum.game_draw(),
            hard_start_share=run.curriculum.hard_start_share,
            heading_bound=heading_bound,
        )
    except KeyboardInterrupt:
        fail(STARTUP_INTERRUPTED)
    except ValueError as error:  # a combination of options the vec env cannot play
        fail(str(error))
    try:
        try:
            model = _start_model(env, algo, run)
            evaluator = None
            if run.eval_every:
                evaluator = RatioEvalCallback(
                    role,
                    eval_opponents or opponents,
                    game,
                    eval_every=run.eval_every,
                    episodes=run.eval_episodes,
                    seed=run.seed,
                )
        except KeyboardInterrupt:
            fail(STARTUP_INTERRUPTED)
        run_dir = run_dir or new_run_dir(run.runs_dir, run.experiment or experiment, run.seed)
        save_config(
            run_dir,
            _with_run(args, run),
            role=role,
            opponents=list(opponents),
            resumed_from=str(run.resume) if run.resume else None,
        )
        model.tensorboard_log = str(run_dir / "tb")
        model.corner_tracking = {
            "role": role,
            "algorithm": algorithm_of(model),
            "heading_actions": run.layers.heading_actions,
            HEADING_BOUND_KEY: heading_bound,
            "canonical_frame": run.layers.canonical_frame,
            SEES_GAME: run.curriculum.game_draw() is not None,
        }
        prefix = model.corner_tracking["algorithm"]
        checkpoints = run_dir / "checkpoints"
        if run.imitation.imitate:
            _imitate(model, role, opponents, game, run, checkpoints)
        # SB3 collects whole rollouts (n_steps per env on policy, a step of every env off
        # policy), so a run ends on the first whole rollout at or past total_timesteps; asking
        # for exactly that many keeps the progress bar's total true.
        rollout = run.n_envs * (1 if algorithm_entry(prefix).off_policy else algo.n_steps)
        # > 0 (RunArgs.validate), or 0 for imitation alone.
        remaining = run.total_timesteps - model.num_timesteps
        remaining = -(-remaining // rollout) * rollout
        if remaining > 0:
            if run.imitation.imitate and run.imitation.imitation_log_std is not None:
                set_action_noise(
                    model, run.imitation.imitation_log_std
                )  # the noise RL explores with
            print(
                f"training the {role} against {', '.join(opponents)} for {remaining} steps "
                f"({model.num_timesteps + remaining} in all) in {run_dir}",
                flush=True,
            )
            callbacks: list[BaseCallback] = [
                AtomicCheckpointCallback(
                    save_freq=max(run.checkpoint_every // run.n_envs, 1),
                    save_path=str(checkpoints),
                    name_prefix=prefix,
                )
            ]
            if run.imitation.imitate and run.imitation.imitation_critic_steps:
                callbacks.append(CriticWarmup(run.imitation.imitation_critic_steps))
            if evaluator is not None:
                evaluator.csv_path = run_dir / "eval.csv"
                callbacks.append(evaluator)
            try:
                model.learn(
                    total_timesteps=remaining,
                    callback=CallbackList(callbacks),
                    progress_bar=run.progress_bar,
                    reset_num_timesteps=run.resume is None,
                    tb_log_name="run",
                )
            except KeyboardInterrupt:
                # Interrupted inside a step of subproc's workers, some replies may be unread:
                # close() asks them to end without reading them (`ProcessPymunkGames.close`).
                path = checkpoints / f"{prefix}_{model.num_timesteps}_steps.zip"
                _save_or_fail(model, path)
                print(f"\ninterrupted: saved {path}; continue with --resume {path}")
                raise SystemExit(130) from None
            except WriteError as error:  # a checkpoint the disk would not take
                fail(str(error))
        else:
            print(f"imitation only (--total-timesteps 0): no reinforcement learning in {run_dir}")
        model_path = run_dir / "model.zip"
        _save_or_fail(model, model_path)
    finally:
        env.close()
    return TrainResult(
        run_dir, model_path, model.num_timesteps, evaluator.history if evaluator else []
    )


def run_heading_bound(run: RunArgs) -> float:
    """The half-width of the run's heading action space (`training.layers.wrappers.heading_space`):
    --heading-bound for a new model, the one a resumed model was trained in (read from its
    metadata: 1, the env's box, for models from before the entry)."""
    if run.resume is None:
        return run.layers.heading_bound
    return saved_heading_bound(model_metadata(read_model_data(run.resume)))


def _imitate(
    model: Any, role: Role, opponents: Sequence[str], game: GameArgs, run: RunArgs, folder: Path
) -> None:
    """The imitation warm start (`training.sb3.imitation`), saved as `<folder>/ppo_imitation.zip`:
    the policy before any reinforcement learning, to measure what imitation alone achieves."""
    print(f"imitating {run.imitation.imitate} before reinforcement learning", flush=True)
    try:
        imitate(
            model,
            role,
            run.imitation.imitate,
            opponents,
            game,
            rounds=run.imitation.imitation_rounds,
            episodes=run.imitation.imitation_episodes,
            epochs=run.imitation.imitation_epochs,
            seed=run.seed,
            spiral_share=run.imitation.imitation_spiral_share,
            game_draw=run.curriculum.game_draw(),
        )
    except KeyboardInterrupt:
        print("\ninterrupted during imitation: no model saved")
        raise SystemExit(130) from None
    _save_or_fail(model, folder / "ppo_imitation.zip")


def _save_or_fail(model: Any, path: Path) -> None:
    """`save_model`, or exit with status 2 and its one-line error."""
    try:
        save_model(model, path)
    except WriteError as error:
        fail(str(error))


def _with_run(args: Any, run: RunArgs) -> Any:
    """The script's arguments `args` with `run` (the resumed run's, inherited settings
    included) in place of their run options, so that `config.json` records what the run used
    and a resume of this run inherits it in turn."""
    if isinstance(args, RunArgs):
        return run
    run_field = getattr(args, "run", None)
    if is_dataclass(args) and not isinstance(args, type) and isinstance(run_field, RunArgs):
        return replace(args, run=run)
    return args


def _resumed_run(run: RunArgs, checkpoint: Path) -> RunArgs:
    """`run` with the settings it inherits from the run that wrote `checkpoint`, or exit with
    status 2 where that run's config.json gives one out of range (before anything is written)."""
    try:
        return inherit_run_settings(run, resumed_run_settings(checkpoint))
    except ValueError as error:
        fail(f"resume {str(checkpoint)!r}: {error}")


def resumed_run_settings(checkpoint: Path) -> dict[str, Any]:
    """The run options saved in the `config.json` of the run that wrote `checkpoint` (a final
    `<run>/model.zip` or a `<run>/checkpoints/*.zip`), or {} where there is none (or it records
    no run options); ValueError, naming the file, where one is there but no JSON."""
    for folder in (checkpoint.parent, checkpoint.parent.parent):
        path = folder / "config.json"
        if path.is_file():
            record = read_json(path, f"its config.json {str(path)!r}")
            args = record.get("args") if isinstance(record, dict) else None
            saved = args.get("run") if isinstance(args, dict) else None
            return saved if isinstance(saved, dict) else {}
    return {}


def inherit_run_settings(run: RunArgs, saved: dict[str, Any]) -> RunArgs:
    """`run` with the `INHERITED_ON_RESUME` options of `saved` wherever `run` has the default.

    A config.json is data: what it gives is checked as the command line's values are, and a
    value the command line would refuse is refused (ValueError naming the option), not taken."""
    defaults = {f.name: f.default for f in fields(RunArgs)}
    taken = {}
    for name in INHERITED_ON_RESUME:
        if name not in saved or getattr(run, name) != defaults[name]:
            continue
        value, kind = saved[name], type(defaults[name])
        if type(value) is not kind:
            raise ValueError(f"its config.json: {name} must be a {kind.__name__}, got {value!r}")
        taken[name] = value
    inherited = replace(run, **taken)
    try:
        if inherited.experiment:
            check_experiment(inherited.experiment)
        check_evaluation(inherited.eval_every, inherited.eval_episodes)
    except ValueError as error:
        raise ValueError(f"its config.json: {error}") from None
    return inherited


def _start_model(env: Any, algo: AlgoArgs, run: RunArgs) -> Any:
    """The model to train: `run.resume`'s checkpoint on `env`, or a new one."""
    if run.resume is None:
        return algo.build(env, run.seed, None)
    model = load_model(run.resume, env=env)
    algorithm = algorithm_of(model)
    if algorithm_entry(algorithm).off_policy:
        # SB3 keeps replay buffers as pickles, and unpickling a file can run code from it.
        print(
            f"resume: {algorithm.upper()} starts with an empty replay buffer (saved buffers are "
            f"pickles: not loaded)"
        )
    return model
