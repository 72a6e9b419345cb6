"""Train the pursuer and the evader on Ray RLlib: self-play, or one side against a fixed player.

    python -m training.rllib.self_play --total-timesteps 200000              # self-play
    python -m training.rllib.self_play --pursuer analytic --total-timesteps 200000
    python -m training.rllib.self_play --address auto --num-env-runners 16   # on a Ray cluster

Multi-agent PPO (RLlib's new API stack) on the parallel game as an RLlib env
(`training.rllib.env`), with one RLlib module per learning role (module id = agent id).
`--pursuer learned --evader learned` (the default) trains both against each other; naming a
player instead (`--pursuer analytic`, any spec of `training.evaluation.evaluate`: a scripted name,
an SB3 `.zip`, an exported `.rllib.json`) holds that side fixed: the env plays it from its own
observation, as `SingleAgentEnv` does, and only the other side has a module. Needs the
distributed extra (from the clone: `pip install -e ".[train,distributed]"`).

Everything goes into one run folder, as for the SB3 scripts: `config.json`, `tb/` (TensorBoard:
each module's mean episode return, episode length, env steps per second, seconds sampling and
learning per iteration), `checkpoints/ppo_<steps>_steps/` and, at the end, each learned role's
`<role>.rllib.json` and `<role>.pt` (`training.rllib.players`: data only, no pickle; a player
spec for `training.evaluation.evaluate`). The modules see the raw observation and output raw
velocity commands (no corner features, heading actions, canonical frame or value shaping, which the
SB3 scripts add).
`--resume` a checkpoint folder (or a finished run's folder) to go on from its weights and its
step count; as a resumed SB3 SAC starts with an empty buffer, a resumed run starts with fresh
optimizer statistics (RLlib keeps them in pickles, and the project loads no pickle from a file).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from importlib.util import find_spec
from pathlib import Path
from typing import Annotated, Any

import tyro

from corner_env import Role
from training.args import GameArgs
from training.cli import fail, parse
from training.files import read_json, write_text_atomically
from training.players.registry import check_spec
from training.players.specs import RLLIB_SUFFIX
from training.runs import check_creatable_dir, check_experiment, new_run_dir, save_config

if find_spec("ray") is None:  # said before any work, not as a traceback deep in an import
    message = (
        "training.rllib.self_play needs Ray RLlib, from the distributed extra: from the clone, "
        'run `pip install -e ".[train,distributed]"`'
    )
    if __name__ == "__main__":  # the tool itself: one line and status 2, as its other errors
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)
    raise ImportError(message)

LEARNED = "learned"  # the value of --pursuer / --evader that trains a module for the role
ROLES: tuple[Role, Role] = ("pursuer", "evader")
PROGRESS = "progress.json"  # a checkpoint's step count and the roles it holds


@dataclass
class RLlibArgs:
    """Multi-agent PPO on Ray RLlib: self-play, or one role against a fixed player."""

    pursuer: str = LEARNED
    """learned (train a pursuer module) or a pursuer held fixed: analytic, analytic_feedback,
    star_seeking, a saved model (.zip) or an exported RLlib module (.rllib.json)."""
    evader: str = LEARNED
    """learned (train an evader module) or an evader held fixed: plan_aware, shadow_seeking,
    corner_rush, random, a saved model (.zip) or an exported RLlib module (.rllib.json)."""
    total_timesteps: int = 200_000
    """Env steps to train for in all (a resumed run counts the steps it already has)."""
    seed: int = 0
    """Seed of the networks and of the envs' starts (RLlib seeds each env runner from it)."""
    num_env_runners: int = 1
    """Processes that sample episodes (0: sample in the driver). On a cluster, as many as it
    has CPUs to spare."""
    num_envs_per_env_runner: int = 1
    """Games each env runner steps, its policy acting on all of them in one batch."""
    num_learners: int = 0
    """Learner processes (0: learn in the driver); more to spread the updates over a cluster."""
    train_batch_size: int = 2000
    """Env steps per training iteration, over all env runners."""
    minibatch_size: int = 250
    """PPO minibatch size."""
    num_epochs: int = 10
    """PPO passes over each iteration's batch."""
    learning_rate: float = 3e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount factor, in (0, 1]."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer widths (tanh) of each module's encoder, shared by its policy and value."""
    sample_timeout_s: float = 600.0
    """Seconds an iteration waits for its samples; RLlib's 60 s came back empty on two loaded
    cores, so the default is generous."""
    address: Annotated[str | None, tyro.conf.arg(metavar="ADDRESS")] = None
    """Ray cluster to join (host:port, or auto); none: the RAY_ADDRESS variable if set, else a
    local Ray started with --num-cpus."""
    num_cpus: Annotated[int | None, tyro.conf.arg(metavar="N")] = None
    """CPUs a local Ray may use (none: all); ignored when joining a cluster."""
    runs_dir: Path = Path("runs")
    """Folder under which each run gets its own folder."""
    experiment: str = ""
    """Name of the run folder's first part; '' names it rllib_selfplay or rllib_<role>."""
    checkpoint_every: int = 50_000
    """Export the learned modules to checkpoints/ every this many env steps."""
    resume: Annotated[Path | None, tyro.conf.arg(metavar="PATH")] = None
    """A checkpoint folder (or a finished run's folder) to continue from: its weights and steps."""
    game: Annotated[GameArgs, tyro.conf.OmitArgPrefixes] = field(default_factory=GameArgs)

    def learning(self) -> list[Role]:
        """The roles that train a module."""
        return [role for role in ROLES if getattr(self, role) == LEARNED]

    def fixed(self) -> dict[str, str]:
        """{role: spec} of the roles held fixed."""
        return {role: getattr(self, role) for role in ROLES if getattr(self, role) != LEARNED}

    def _check_sizes(self) -> None:
        at_least_one = ("total_timesteps", "train_batch_size", "minibatch_size", "num_epochs")
        for name in (*at_least_one, "num_envs_per_env_runner", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}")
        for name in ("num_env_runners", "num_learners"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be a whole number >= 0, got {getattr(self, name)}")
        if self.minibatch_size > self.train_batch_size:
            raise ValueError(
                f"minibatch_size ({self.minibatch_size}) must not exceed train_batch_size "
                f"({self.train_batch_size})"
            )

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        if not self.learning():
            raise ValueError("pursuer and evader are both fixed: make one of them 'learned'")
        for role, spec in self.fixed().items():
            check_spec(spec, role)  # type: ignore[arg-type]
        self._check_sizes()
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in (0, 1], got {self.gamma}")
        if not self.net_arch or min(self.net_arch) < 1:
            raise ValueError(f"net_arch must be layer widths >= 1, got {self.net_arch}")
        if not self.sample_timeout_s > 0:
            raise ValueError(f"sample_timeout_s must be positive, got {self.sample_timeout_s}")
        if self.num_cpus is not None and self.num_cpus < 1:
            raise ValueError(f"num_cpus must be a whole number >= 1, got {self.num_cpus}")
        self.game.check_players({role: [spec] for role, spec in self.fixed().items()})
        if self.resume is not None:
            done = resume_steps(self.resume, self.learning())
            if self.total_timesteps <= done:
                raise ValueError(
                    f"total_timesteps ({self.total_timesteps}) must exceed the {done} steps the "
                    f"resumed checkpoint already has"
                )
        if self.experiment:
            check_experiment(self.experiment)
        check_creatable_dir(self.runs_dir, "runs_dir")


def resume_steps(folder: Path, roles: Sequence[Role]) -> int:
    """The steps of the checkpoint in `folder`, after checking it holds every role in `roles`
    (and that their weights load weights-only); ValueError naming what is missing."""
    from training.rllib.players import module_state  # torch, once the other arguments are good

    progress = Path(folder) / PROGRESS
    try:
        steps = int(read_json(progress, PROGRESS)["env_steps"])
    except (ValueError, KeyError, TypeError):
        raise ValueError(f"resume: {str(folder)!r} holds no readable {PROGRESS}") from None
    for role in roles:
        module_state(Path(folder) / f"{role}{RLLIB_SUFFIX}")
    return steps


def build_config(args: RLlibArgs) -> Any:
    """The RLlib `PPOConfig` of a run."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from training.rllib.env import CornerTrackingMultiAgentEnv

    learning = args.learning()
    model = DefaultModelConfig(fcnet_hiddens=list(args.net_arch), fcnet_activation="tanh")
    env_config = {"game": asdict(args.game), "fixed": args.fixed()}
    # Each env runner's share of the batch, in whole steps per game.
    runners = max(args.num_env_runners, 1) * args.num_envs_per_env_runner
    fragment = max(1, args.train_batch_size // runners)
    return (
        PPOConfig()
        .environment(CornerTrackingMultiAgentEnv, env_config=env_config)
        .multi_agent(
            policies=set(learning),
            policy_mapping_fn=lambda agent_id, episode, **kwargs: agent_id,
        )
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={role: RLModuleSpec(model_config=model) for role in learning}
            )
        )
        .env_runners(
            num_env_runners=args.num_env_runners,
            num_envs_per_env_runner=args.num_envs_per_env_runner,
            rollout_fragment_length=fragment,
            sample_timeout_s=args.sample_timeout_s,
            num_cpus_per_env_runner=1,
        )
        .learners(num_learners=args.num_learners)
        .training(
            train_batch_size_per_learner=args.train_batch_size // max(args.num_learners, 1),
            minibatch_size=args.minibatch_size,
            num_epochs=args.num_epochs,
            lr=args.learning_rate,
            gamma=args.gamma,
        )
        .debugging(seed=args.seed, log_level="ERROR")
        .reporting(metrics_num_episodes_for_smoothing=20)
    )


def init_ray(args: RLlibArgs) -> None:
    """Join the cluster at --address (or RAY_ADDRESS), else start a local Ray."""
    import ray

    if ray.is_initialized():
        return
    address = args.address or os.environ.get("RAY_ADDRESS")
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)


def export_roles(algo: Any, roles: Sequence[Role], folder: Path, env_steps: int) -> None:
    """Each learned role's module as `<role>.rllib.json` and `.pt` in `folder`, and the step
    count in `progress.json`."""
    from training.rllib.players import export_module

    folder.mkdir(parents=True, exist_ok=True)
    # The learners' modules (value head included), not the env runners' inference-only copies.
    results = algo.learner_group.foreach_learner(lambda learner: learner.module)
    modules = next(iter(results)).get()  # every learner holds the same weights
    for role in roles:
        path = folder / f"{role}{RLLIB_SUFFIX}"
        export_module(modules[role], path, role, {"env_steps": env_steps})
    # Last, and whole or not at all: a checkpoint with its progress holds every role's module.
    write_text_atomically(
        folder / PROGRESS, json.dumps({"env_steps": env_steps, "roles": list(roles)})
    )


def restore_roles(algo: Any, roles: Sequence[Role], folder: Path) -> None:
    """Load each role's weights from the export in `folder` into the learners, then the env
    runners."""
    from training.rllib.players import module_state

    states = {role: module_state(folder / f"{role}{RLLIB_SUFFIX}") for role in roles}
    algo.set_state({"learner_group": {"learner": {"rl_module": states}}})


def log_iteration(writer: Any, result: dict[str, Any], env_steps: int, rate: float) -> None:
    """An iteration's figures to TensorBoard, at its env step count."""
    runners = result.get("env_runners", {})
    for role, value in runners.get("module_episode_returns_mean", {}).items():
        writer.add_scalar(f"rollout/{role}_return_mean", value, env_steps)
    if "episode_len_mean" in runners:
        writer.add_scalar("rollout/ep_len_mean", runners["episode_len_mean"], env_steps)
    writer.add_scalar("time/env_steps_per_s", rate, env_steps)
    # Where an iteration's time goes: waiting for the env runners' samples, and the PPO update.
    timers = result.get("timers", {})
    for name, key in (
        ("sample_s", "env_runner_sampling_timer"),
        ("learn_s", "learner_update_timer"),
    ):
        if key in timers:
            writer.add_scalar(f"time/{name}", timers[key], env_steps)


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = parse(RLlibArgs, argv, __doc__)
    from torch.utils.tensorboard import SummaryWriter

    learning = args.learning()
    name = "selfplay" if len(learning) == 2 else learning[0]
    start = resume_steps(args.resume, learning) if args.resume is not None else 0
    init_ray(args)
    algo = build_config(args).build_algo()
    if args.resume is not None:  # before the run folder, so that a misfit writes nothing
        try:
            restore_roles(algo, learning, args.resume)
        except RuntimeError as err:  # torch's load_state_dict on tensors of other shapes
            algo.stop()
            first = str(err).splitlines()[0]
            fail(f"resume: {str(args.resume)!r} does not fit these modules (--net-arch?): {first}")
    run_dir = new_run_dir(args.runs_dir, args.experiment or f"rllib_{name}", args.seed)
    save_config(run_dir, args, learning=learning, fixed=args.fixed(), resumed_from_steps=start)
    writer = SummaryWriter(str(run_dir / "tb"))
    env_steps, next_checkpoint = start, start + args.checkpoint_every
    began = time.perf_counter()
    try:
        while env_steps < args.total_timesteps:
            t0 = time.perf_counter()
            result = algo.train()
            sampled = int(result["env_runners"]["num_env_steps_sampled_lifetime"])
            steps_now = start + sampled
            log_iteration(
                writer, result, steps_now, (steps_now - env_steps) / (time.perf_counter() - t0)
            )
            env_steps = steps_now
            if env_steps >= next_checkpoint:
                export_roles(
                    algo, learning, run_dir / "checkpoints" / f"ppo_{env_steps}_steps", env_steps
                )
                next_checkpoint = env_steps + args.checkpoint_every
        export_roles(algo, learning, run_dir, env_steps)
    finally:
        writer.close()
        algo.stop()
    wall = time.perf_counter() - began
    players = {role: run_dir / f"{role}{RLLIB_SUFFIX}" for role in learning}
    print(
        f"trained {', '.join(learning)} for {env_steps - start} env steps in {wall:.0f} s "
        f"({(env_steps - start) / wall:.0f} steps/s); players: "
        + ", ".join(str(p) for p in players.values())
    )
    return {"run_dir": run_dir, "players": players, "env_steps": env_steps, "wall_s": wall}


if __name__ == "__main__":
    main()
