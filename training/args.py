"""The training scripts' arguments, as dataclasses that `tyro` turns into the CLI: the game and its
starts, the learner's hyperparameters, the run's bookkeeping."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import tyro

from corner_env import GameConfig, Role
from policies.starts import MARGIN_STEPS, MIN_VALUE, Terminal, WinnableRule
from policies.value import SOLVED
from training.layers.game_randomisation import GameDraw, sees_game
from training.players.registry import SCRIPTED_PLAYERS, check_spec, scripted_names
from training.runs import check_creatable_dir, check_experiment
from training.sb3.algorithms import AlgorithmName, PresetName, algorithm_entry, preset
from training.sb3.model_files import (
    MAX_HEADING_BOUND,
    load_model,
    model_algorithm,
    model_metadata,
    read_model_data,
    saved_heading_bound,
)

# The vec envs training plays in (`training.layers.vec_envs.make_vec_env`); "dummy" is pymunk's
# old name, which the shipped models' recorded commands give.
VecEnvKind = Literal["pymunk", "batched", "subproc", "dummy"]
# The evader's heading bound (`training.layers.wrappers.heading_space`): measured in the README, a
# PPO evader trained in this box beats one trained in the env's (<= 1.05 on 83 % of the default
# suite's starts, against 66 %); the pursuer's default stays the env's box, 1.
WIDE_HEADING_BOUND = 1000.0
# Most episodes per periodic evaluation: each evaluation plays them all, between two rollouts.
MAX_EVAL_EPISODES = 10_000
# A range of one game parameter to draw from (`training.layers.game_randomisation.GameDraw`), or
# None.
ParameterRange = Annotated[tuple[float, float] | None, tyro.conf.arg(metavar="LOW HIGH")]


@dataclass(frozen=True)
class GameArgs(GameConfig):
    """The game's parameters (`corner_env.GameConfig`'s own fields, validated the same way) and
    the start distribution.

    A finite --sensing-range is a game the analysis does not solve
    (`corner_env.config.Scenario`): it needs --no-winnable-starts, and the scripts refuse the
    analytic players in it (`check_players`)."""

    winnable_starts: bool = True
    """Draw only random starts the evader wins (t_f* of at least --winnable-min-value and below
    the horizon, by the margin --winnable-margin): the env's start distribution conditioned on
    that. On by default: from most of the env's starts the pursuer reaches S* whatever happens,
    and on those no ratio to t_f* exists to learn or to measure (--no-winnable-starts for them)."""
    winnable_terminals: tuple[Terminal, ...] = ("bar", "corner")
    """With --winnable-starts, only starts whose optimal play ends this way: bar (the evader
    crosses the final bar, where t_f* is tight) or corner (it reaches the corner first)."""

    winnable_margin: int = MARGIN_STEPS
    """With --winnable-starts, only starts the evader still wins when it starts this many steps
    of its own travel (evader_speed * dt each) farther from the corner: this drops the near-ties
    that the game's discrete time decides either way (0 keeps them)."""
    winnable_min_value: float = MIN_VALUE
    """With --winnable-starts, only starts with t_f* of at least this many seconds (>= 0, below
    the horizon): where t_f* is a step or two, the step at which the env sees the escape is most
    of T, and ratios T / t_f* run into the hundreds (0 keeps those starts)."""

    def config(self) -> GameConfig:
        """The game's `GameConfig` (the fields were validated when these arguments were made)."""
        config = GameConfig(**{f.name: getattr(self, f.name) for f in fields(GameConfig)})
        if self.winnable_starts and config.scenario != SOLVED:
            raise ValueError(
                f"winnable_starts judges starts by t_f*, the value of {SOLVED}, got "
                f"{config.scenario}: give --no-winnable-starts with a finite --sensing-range"
            )
        rule = self._rule()  # its own fields are validated whether or not it is used
        if self.winnable_starts:  # the rule against this game only where it draws the starts
            rule.check_game(config)
        return config

    def check_players(self, players: Mapping[str, Sequence[str]]) -> None:
        """ValueError naming the option (a key of `players`, whose specs it maps to) of the first
        scripted player that refuses this game: the analytic players and those built on the
        game's value play only the game it solves (`policies.value.check_solved`). Saved models
        and the other scripted players play any game."""
        config = self.config()

        def refusal(name: str) -> str | None:
            try:
                SCRIPTED_PLAYERS[name].build(config, 0)
            except ValueError as error:
                return str(error)
            return None

        for option, specs in players.items():
            for spec in specs:
                problem = refusal(spec) if spec in SCRIPTED_PLAYERS else None
                if problem is not None:
                    role = SCRIPTED_PLAYERS[spec].role
                    usable = [n for n in scripted_names(role) if refusal(n) is None]
                    raise ValueError(
                        f"{option}: {spec}: {problem}; in this game the {role} may be one of "
                        f"{usable} or a saved model"
                    )

    def _rule(self) -> WinnableRule:
        return WinnableRule(self.winnable_terminals, self.winnable_margin, self.winnable_min_value)

    def start_rule(self) -> WinnableRule | None:
        """The rule random starts are drawn by, or None for the env's own starts."""
        return self._rule() if self.winnable_starts else None


@dataclass
class AlgoArgs:
    """Hyperparameters of the learner. PPO's are CleanRL's continuous-control defaults but for a
    short rollout per game and a large minibatch, for the batched engine's many games (fewer,
    cheaper updates on a CPU); SAC's are SB3's. Not tuned per game.

    A preset (`training.sb3.algorithms.PRESETS`) gives every hyperparameter left at its default
    here its own value; one given explicitly, if it differs from the default, is kept."""

    preset: PresetName = "default"
    """Named hyperparameters to start from (`training/sb3/hyperparameters.json`): default,
    pymunk_ppo (for --vec-env pymunk or subproc with --n-envs 4) or sac; the other options
    override it."""
    algorithm: AlgorithmName = "ppo"
    """Learning algorithm: ppo or sac."""
    learning_rate: float = 3e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount factor, in (0, 1]."""
    n_steps: int = 32
    """PPO: steps per environment per rollout (x n_envs = 8192 by default: 256 games of the
    batched engine; with the pymunk env's vec envs, --n-envs 4 and --preset pymunk_ppo)."""
    batch_size: int = 2048
    """Minibatch size (PPO and SAC): large, since SB3's update costs about the same per
    minibatch whatever its size (benchmarks/bench_batched_training.py)."""
    n_epochs: int = 10
    """PPO: passes over each rollout."""
    ent_coef: float = 0.0
    """PPO: entropy bonus weight."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the policy and value networks."""
    corner_features: bool = True
    """Feed the networks each position's direction and distance from the corner besides the
    raw observation (`training.features.CornerFeatures`; measured: a PPO evader with them is
    better after 0.7 M steps than one without after 2 M)."""
    buffer_size: int = 200_000
    """SAC: replay buffer capacity, transitions."""
    learning_starts: int = 1000
    """SAC: transitions collected before the first update."""

    def __post_init__(self) -> None:
        defaults = AlgoArgs.__dataclass_fields__
        for name, value in preset(self.preset).items():
            if name not in defaults or name == "preset":
                raise ValueError(f"preset {self.preset!r} sets {name!r}, no hyperparameter")
            if getattr(self, name) == defaults[name].default:
                setattr(self, name, tuple(value) if isinstance(value, list) else value)

    def validate(self) -> None:
        """ValueError naming the first hyperparameter out of range."""
        algorithm_entry(self.algorithm)
        if not (self.learning_rate > 0 and math.isfinite(self.learning_rate)):
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in (0, 1], got {self.gamma}")
        for name in ("n_steps", "batch_size", "n_epochs", "buffer_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0:
            raise ValueError(f"learning_starts must be >= 0, got {self.learning_starts}")
        if self.ent_coef < 0:
            raise ValueError(f"ent_coef must be >= 0, got {self.ent_coef}")
        if not self.net_arch or min(self.net_arch) < 1:
            raise ValueError(f"net_arch must be layer widths >= 1, got {self.net_arch}")

    def policy_kwargs(self) -> dict[str, Any]:
        """The network's shape for SB3's `policy_kwargs`."""
        kwargs: dict[str, Any] = dict(net_arch=list(self.net_arch))
        if self.corner_features:
            from training.features import CornerFeatures  # lazily: torch, not for --help

            kwargs["features_extractor_class"] = CornerFeatures
        return kwargs

    def build(self, env: Any, seed: int, tensorboard_log: str | None) -> Any:
        """A new model of this algorithm on `env`, on the CPU."""
        entry = algorithm_entry(self.algorithm)
        common = dict(
            learning_rate=self.learning_rate,
            gamma=self.gamma,
            batch_size=self.batch_size,
            policy_kwargs=self.policy_kwargs(),
            seed=seed,
            device="cpu",
            tensorboard_log=tensorboard_log,
            verbose=0,
        )
        own = {name: getattr(self, name) for name in entry.arguments}
        return entry.sb3_class()("MlpPolicy", env, **own, **common)


@dataclass
class LayerArgs:
    """The layers between the learner and the game (`training.layers`): its actions, its frame,
    its reward."""

    heading_actions: bool = False
    """Actions are headings at top speed (`HeadingActions`); saved with the model."""
    heading_bound: float = 1.0
    """Half-width of the heading learner's action box, in [1, 1e6]; SB3 clips actions to it,
    see `training.layers.wrappers.heading_space`. Saved with the model; a resumed one keeps its
    own."""
    canonical_frame: bool = False
    """The learner plays every game mirrored so that the pursuer is below the corner: the
    planner's reduction, done by `CanonicalFrame`; saved with the model."""
    value_shaping: bool = False
    """Add potential-based shaping with the game's value to the rewards (`VecValueShaping`)."""

    def validate(self) -> None:
        """ValueError naming the first option out of range."""
        check_heading_bound(self.heading_bound, "heading_bound")


@dataclass
class CurriculumArgs:
    """What the learner plays beyond the game's own starts: games drawn per episode and the
    starts it played worst."""

    corner_angle_range: ParameterRange = None
    """Draw each training episode's corner angle uniformly from [LOW, HIGH] radians (`angles`
    suite: 0.5 2.5) and show the learner the game's parameters (saved with the model, fed by
    evaluation and the score cards; `training.layers.game_randomisation`), on every --vec-env."""
    evader_speed_range: ParameterRange = None
    """Draw every training episode's evader speed uniformly from [LOW, HIGH] (the `speeds`
    suite's: 0.3 1.3, with --pursuer-speed 1), as --corner-angle-range does the angle; with both,
    both are drawn."""
    hard_start_share: float = 0.0
    """Share of the episodes that replay a start where the learner did worst, a curriculum
    that needs --winnable-starts (`training.layers.starts.HardStarts`)."""

    def game_draw(self) -> GameDraw | None:
        """The games training draws from (`training.layers.game_randomisation.GameDraw`), or None
        for one game."""
        if self.corner_angle_range is None and self.evader_speed_range is None:
            return None
        return GameDraw(self.corner_angle_range, self.evader_speed_range)

    def validate(self) -> None:
        """ValueError naming the first option out of range."""
        if not 0.0 <= self.hard_start_share <= 1.0:
            raise ValueError(f"hard_start_share must lie in [0, 1], got {self.hard_start_share}")
        self.game_draw()  # its ranges validated


@dataclass
class ImitationArgs:
    """Imitation of a teacher before reinforcement learning (`training.sb3.imitation`)."""

    imitate: str = ""
    """Before reinforcement learning, fit the policy to this teacher, a player of the learner's
    role (analytic_feedback for a pursuer): behaviour cloning, then --imitation-rounds rounds of
    DAgger (`training.sb3.imitation`; PPO only). '' starts from a random policy."""
    imitation_rounds: int = 4
    """DAgger rounds after behaviour cloning: the learner plays, the teacher labels its states."""
    imitation_episodes: int = 100
    """Episodes per imitation round (against the training opponents, on the training starts)."""
    imitation_epochs: int = 80
    """Passes of the fit over all states gathered so far, after each round."""
    imitation_spiral_share: float = 0.0
    """Share of imitation episodes (drawn at random) that start where the optimal pursuit rides
    a spiral, a curriculum for the rare words learners miss (`training.sb3.imitation`)."""
    imitation_critic_steps: int = 0
    """With --imitate, the first this many steps of reinforcement learning train the value
    network alone, the imitated actor frozen (`training.sb3.imitation.CriticWarmup`). Off: measured
    in the README, PPO kept the imitated evader better without it (on 3 of 3 pairs of runs)."""
    imitation_log_std: float | None = -1.0
    """With --imitate, the log standard deviation of the action noise that reinforcement learning
    starts from (None: PPO's initial 0, a standard deviation of 1, which undid most of the
    imitated evader's gain in 1 M steps)."""

    def validate(self, role: Role | None, game_draw: GameDraw | None, resume: Path | None) -> None:
        """ValueError naming the first option out of range, or one given without --imitate."""
        for name in ("imitation_episodes", "imitation_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}")
        if self.imitation_rounds < 0:
            raise ValueError(
                f"imitation_rounds must be a whole number >= 0, got {self.imitation_rounds}"
            )
        if not 0.0 <= self.imitation_spiral_share <= 1.0:
            raise ValueError(
                f"imitation_spiral_share must lie in [0, 1], got {self.imitation_spiral_share}"
            )
        if self.imitation_critic_steps < 0:
            raise ValueError(
                f"imitation_critic_steps must be a whole number >= 0, "
                f"got {self.imitation_critic_steps}"
            )
        log_std = self.imitation_log_std
        if log_std is not None and not -10.0 <= log_std <= 2.0:
            raise ValueError(f"imitation_log_std must lie in [-10, 2], got {log_std}")
        if not self.imitate:
            # Imitation's options mean nothing without a teacher: say so, not ignore them.
            for option in fields(self):
                if option.name.startswith("imitation_"):
                    if getattr(self, option.name) != option.default:
                        raise ValueError(
                            f"{option.name} takes effect only with --imitate: give a teacher "
                            f"with --imitate, or leave the option out"
                        )
            return
        if role is not None:
            try:
                check_spec(self.imitate, role)
            except ValueError as error:
                raise ValueError(f"imitate: {error}") from None
        check_spiral_share(self.imitation_spiral_share, game_draw)
        if resume is not None:
            raise ValueError("imitate starts a new policy: give no --resume with it")


@dataclass
class RunArgs:
    """The run's bookkeeping, and the training's options by concern: layers, curriculum,
    imitation."""

    total_timesteps: int = 200_000
    """Environment steps to train for in all (a resumed run counts the steps it already has),
    rounded up to whole rollouts (n_steps * n_envs for PPO, n_envs for SAC); 0 with --imitate
    saves the imitated policy alone."""
    seed: int = 0
    """Seed of everything: networks, envs' starts, opponent pools."""
    n_envs: int = 256
    """Games played at once: 256 in the batched engine (with --vec-env pymunk or subproc, 4:
    the network acts on all copies in one batch; benchmarks/bench_training.py)."""
    vec_env: VecEnvKind = "batched"
    """batched: n_envs games in the batched engine; pymunk: a pymunk env per game under the same
    layers (each game plays what its engine twin plays); dummy: pymunk's old name; subproc: the
    pymunk envs in a process each. The pymunk env's settings: --n-envs 4 --preset pymunk_ppo."""
    runs_dir: Path = Path("runs")
    """Folder under which each run gets its own folder."""
    experiment: str = ""
    """Name of the run folder's first part; '' names it after the script (evader, pursuer,
    selfplay)."""
    checkpoint_every: int = 50_000
    """Save a checkpoint every this many environment steps."""
    eval_every: int = 20_000
    """Evaluate the ratios to t_f* every this many environment steps (0: never)."""
    eval_episodes: int = 30
    """Episodes per evaluation (fixed seeded starts)."""
    resume: Annotated[Path | None, tyro.conf.arg(metavar="PATH")] = None
    """Checkpoint (.zip) to continue from, with its hyperparameters and step count; the run's
    experiment name and evaluation settings carry over where this command leaves them at their
    defaults."""
    progress_bar: bool = True
    """Show a progress bar (tqdm + rich)."""
    torch_threads: int = 1
    """Threads torch may use (small networks on 2 cores train fastest with one)."""
    layers: Annotated[LayerArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=LayerArgs)
    curriculum: Annotated[CurriculumArgs, tyro.conf.OmitArgPrefixes] = field(
        default_factory=CurriculumArgs
    )
    imitation: Annotated[ImitationArgs, tyro.conf.OmitArgPrefixes] = field(
        default_factory=ImitationArgs
    )

    def _validate_resume(self, resume: Path, role: Role | None, draws_games: bool) -> None:
        """ValueError unless `resume` is a model this run can go on training."""
        model_algorithm(resume)
        data = read_model_data(resume)
        if sees_game(model_metadata(data)) != draws_games:
            raise ValueError(
                f"resume: {str(resume)!r} was trained "
                f"{'with' if not draws_games else 'without'} the game's parameters in its "
                f"observation: give --corner-angle-range or --evader-speed-range exactly "
                f"when it was"
            )
        saved_bound = saved_heading_bound(model_metadata(data))
        if self.layers.heading_bound not in (1.0, saved_bound):
            raise ValueError(
                f"heading_bound: {str(resume)!r} was trained with heading bound "
                f"{saved_bound:g}, and a resumed run keeps it: give no --heading-bound"
            )
        saved_role = model_metadata(data).get("role", role)
        if saved_role != role:
            raise ValueError(
                f"resume: {str(resume)!r} was trained as the {saved_role}, not the {role}"
            )
        done = int(data.get("num_timesteps", 0))
        if self.total_timesteps <= done:
            raise ValueError(
                f"total_timesteps ({self.total_timesteps}) must exceed the {done} steps the "
                f"resumed checkpoint already has"
            )
        # All of it: a file that cannot load, or not train on, fails before any output.
        load_model(resume, for_training=True)

    def validate(self, role: Role | None = None) -> None:
        """ValueError naming the first argument out of range (or a --resume of another role)."""
        imitate = self.imitation.imitate
        if self.total_timesteps < (0 if imitate else 1):
            raise ValueError(
                f"total_timesteps must be a whole number >= 1 (>= 0 with --imitate), "
                f"got {self.total_timesteps}"
            )
        for name in ("n_envs", "checkpoint_every", "torch_threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}")
        for name in ("eval_every", "eval_episodes"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be a whole number >= 0, got {getattr(self, name)}")
        check_evaluation(self.eval_every, self.eval_episodes)
        if self.vec_env not in get_args(VecEnvKind):
            raise ValueError(
                f"vec_env must be one of {', '.join(get_args(VecEnvKind))}, got {self.vec_env!r}"
            )
        self.layers.validate()
        self.curriculum.validate()
        game_draw = self.curriculum.game_draw()
        self.imitation.validate(role, game_draw, self.resume)
        if self.resume is not None:
            self._validate_resume(self.resume, role, game_draw is not None)
        if self.experiment:
            check_experiment(self.experiment)
        check_creatable_dir(self.runs_dir, "runs_dir")


def check_evaluation(eval_every: int, eval_episodes: int) -> None:
    """ValueError naming the option unless the periodic evaluation's settings are in range (on
    the command line and where a resumed run takes them from its `config.json`)."""
    if eval_every < 0:
        raise ValueError(f"eval_every must be a whole number >= 0, got {eval_every}")
    if not 0 <= eval_episodes <= MAX_EVAL_EPISODES:
        raise ValueError(
            f"eval_episodes must be a whole number in [0, {MAX_EVAL_EPISODES}], got {eval_episodes}"
        )
    if eval_every and not eval_episodes:
        raise ValueError("eval_episodes must be >= 1 when eval_every > 0")


def check_spiral_share(share: float, game_draw: GameDraw | None) -> None:
    """ValueError unless imitation's spiral starts (drawn in the base game) can be had: a share
    of 0 where games are drawn (`training.sb3.imitation.collect` and --imitate both check it)."""
    if game_draw is not None and share:
        raise ValueError(
            "imitation_spiral_share draws its starts in one game: give 0 where games are drawn"
        )


def check_heading_bound(bound: float, name: str) -> None:
    """ValueError naming the option `name` unless `bound` is a heading box's half-width."""
    if not 1.0 <= bound <= MAX_HEADING_BOUND:
        raise ValueError(f"{name} must lie in [1, {MAX_HEADING_BOUND:g}], got {bound}")


def pursuer_run_args() -> RunArgs:
    """A pursuer's default run options (`train_pursuer`, `self_play`): heading actions, the
    canonical frame and value shaping, the setup of the README's measured pursuer."""
    return RunArgs(layers=LayerArgs(heading_actions=True, value_shaping=True, canonical_frame=True))
