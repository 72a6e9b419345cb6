"""Score a pursuer or an evader on named, versioned suites of starts shipped with the library.

    python -m training.evaluation.score_cards --evader runs/<run>/model.zip \\
        --suite default angles speeds
    python -m training.evaluation.score_cards --pursuer runs/<run>/model.zip \\
        --markdown reports/card.md
    python -m training.evaluation.score_cards --pursuer analytic --json reports/analytic.json

The suites (`training/evaluation/suites/<name>.json`, data only: reading one never runs code from
it) were drawn once by `write_suite` and are fixed since: `read_suite` refuses a file whose SHA-256
is not the one `SUITE_SHA256` records, so that scores on a suite stay comparable across versions
of the library and an edited file (a start's game, its t_f*) scores nothing. A new draw is a new
`version` and a new checksum.

| suite     | game of each start                                                    | starts |
|-----------|-----------------------------------------------------------------------|--------|
| `default` | the default game: corner angle pi/2, speeds 1 and 0.6                  | 300    |
| `angles`  | corner angle uniform in [0.5, 2.5] rad, speeds 1 and 0.6               | 300    |
| `speeds`  | corner angle pi/2, evader speed uniform in [0.3, 1.3], pursuer speed 1 | 300    |

Every start is a winnable one (`policies.starts.WinnableRule`'s defaults: the evader wins by
two of its steps, t_f* >= 1 s, at the bar or at the corner); each records its game's parameters and
the planner's t_f*, word and terminal when it was drawn.

The score card (the ratio T / t_f* is `training.evaluation.evaluate`'s, and so are the measures):
* an evader plays every start against the open-loop and the feedback analytic pursuer: escape
  rate, mean, median and 95th percentile of the ratio, share <= 1.05 (1 is the best attack);
* a pursuer plays every start against the evader suite (plan-aware, shadow-seeking, corner-rush,
  random) and the evaders given with `--opponents`; per start its worst (smallest) ratio over
  them, then the minimum, 5th percentile and shares >= 0.9 and >= 0.95 of that worst (the
  analytic pursuer's worst is >= 1);
both overall and split by the planner's word and terminal. It is printed as Markdown, and written
as Markdown (`--markdown`) and as strict JSON with every episode (`--json`). The suites are games
of unlimited sensing, where t_f* is the value: a suite file of another game
(`corner_env.config.Scenario`, a finite sensing range) is refused.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from corner_env import GameConfig, Role, raw_env
from corner_env.config import PER_GAME_FIELDS
from policies import plan_pursuit
from policies.starts import WinnableRule, draw_winnable_start
from training.cli import fail, parse
from training.evaluation.evaluate import (
    EVADER_NEAR,
    PURSUER_NEAR,
    EpisodeResult,
    cell,
    episode_json,
    play_episode,
    player_labels,
    share_key,
    suite_results,
    summarize,
    write_json,
)
from training.files import parse_json, write_text_atomically
from training.players.model_players import seeing_game
from training.players.registry import check_spec, make_player
from training.players.specs import is_model_spec
from training.runs import check_output_file

SUITES_DIR = Path(__file__).resolve().parent / "suites"
SUITE_VERSION = 1  # of the suites drawn by `write_suite` as it is now
SUITE_STARTS = 300
# The game's parameters a start of a suite may set; the others are the suite's "game".
START_PARAMETERS = PER_GAME_FIELDS
# A suite's opponents, part of its definition (`SuiteRecipe`): the pursuers an evader is scored
# against, and the scripted evaders a pursuer's worst ratio is taken over. Named here, so that a
# new player of the registry changes no card.
CARD_PURSUERS = ("analytic", "analytic_feedback")
CARD_EVADERS = ("plan_aware", "shadow_seeking", "corner_rush", "random")
# The SHA-256 of each shipped suite file, as `write_suite` wrote it: what `read_suite` accepts.
SUITE_SHA256 = {
    "default": "9bf7bef33d094dc58adfbdbb32abba5a7c4f2827bca624531f0895d18bbfcd79",
    "angles": "2d06d08f4e341511125ab96ab2e232b891b109a1aac4cc33488e93bf338626b3",
    "speeds": "b3cfe8b2c3c47a9015e0cea15a5e37368854f8397255299731f2ceccc74178db",
}


def _default_game(rng: np.random.Generator) -> dict[str, float]:
    return {}


def _angle_game(rng: np.random.Generator) -> dict[str, float]:
    return {"corner_angle": float(rng.uniform(0.5, 2.5))}


def _speed_game(rng: np.random.Generator) -> dict[str, float]:
    return {"evader_speed": float(rng.uniform(0.3, 1.3))}


@dataclass(frozen=True)
class SuiteRecipe:
    """How a suite was drawn (its description, seed, and the game of each start) and who its
    players meet."""

    description: str
    seed: int
    game: Callable[[np.random.Generator], dict[str, float]]
    pursuers: tuple[str, ...] = CARD_PURSUERS
    """The pursuers an evader plays every start against."""
    evaders: tuple[str, ...] = CARD_EVADERS
    """The scripted evaders a pursuer plays every start against (besides `--opponents`)."""


RECIPES: dict[str, SuiteRecipe] = {
    # The description is the shipped suite's, whose checksum pins it (the game is the default).
    "default": SuiteRecipe(
        "the README's game (corner angle pi/2, speeds 1 and 0.6)", 1, _default_game
    ),
    "angles": SuiteRecipe(
        "corner angle uniform in [0.5, 2.5] rad, speeds 1 and 0.6", 2, _angle_game
    ),
    "speeds": SuiteRecipe(
        "corner angle pi/2, evader speed uniform in [0.3, 1.3], pursuer speed 1", 3, _speed_game
    ),
}


@dataclass(frozen=True)
class SuiteStart:
    """One start of a suite: its game, both positions, and the planner's value when drawn."""

    config: GameConfig
    pursuer: tuple[float, float]
    evader: tuple[float, float]
    tf_star: float
    word: str
    terminal: str


@dataclass(frozen=True)
class Suite:
    name: str
    version: int
    description: str
    starts: tuple[SuiteStart, ...]


def suite_path(name: str, directory: Path = SUITES_DIR) -> Path:
    """The file of the suite `name` (ValueError naming the suites there are)."""
    if name not in RECIPES:
        raise ValueError(f"suite must be one of {sorted(RECIPES)}, got {name!r}")
    return Path(directory) / f"{name}.json"


def file_checksum(path: Path) -> str:
    """SHA-256 of the file's bytes, as hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def draw_suite(name: str, starts: int = SUITE_STARTS) -> dict[str, Any]:
    """The suite `name` as `write_suite` draws it: its JSON content, `starts` starts long.

    Start k's game comes from the recipe, then its positions from `draw_winnable_start` with the
    default rule, all from one generator seeded with the recipe's seed: a draw of n starts is the
    first n of a longer one. A game where no winnable start turns up is drawn again."""
    if starts < 1:
        raise ValueError(f"starts must be a whole number >= 1, got {starts}")
    suite_path(name)  # a known name
    recipe = RECIPES[name]
    rule = WinnableRule()
    base = GameConfig()
    rng = np.random.default_rng(recipe.seed)
    records = []
    while len(records) < starts:
        config = GameConfig(**{**asdict(base), **recipe.game(rng)})
        try:
            pursuer, evader, _ = draw_winnable_start(rng, config, rule)
            # The env's own sight test, which has a tolerance, must accept the start too.
            raw_env.from_config(config).reset(options={"pursuer": pursuer, "evader": evader})
        except ValueError:
            continue
        plan = plan_pursuit(pursuer, evader, **{k: getattr(config, k) for k in START_PARAMETERS})
        records.append(
            {
                **{k: getattr(config, k) for k in START_PARAMETERS},
                "pursuer": list(pursuer),
                "evader": list(evader),
                "tf_star": plan.tracking_time,
                "word": plan.word,
                "terminal": plan.terminal,
            }
        )
    game = {k: v for k, v in base.to_record().items() if k not in START_PARAMETERS}
    return {
        "name": name,
        "version": SUITE_VERSION,
        "description": recipe.description,
        "drawn_by": f"training.evaluation.score_cards.write_suite({name!r})",
        "rule": asdict(rule),
        "game": game,
        "starts": records,
    }


def write_suite(name: str, starts: int = SUITE_STARTS) -> Path:
    """Draw the suite `name` and write its file (for maintainers: a new draw is a new version)."""
    path = suite_path(name)
    write_json(draw_suite(name, starts), path)
    return path


def read_suite(name: str, directory: Path = SUITES_DIR, first: int | None = None) -> Suite:
    """The suite `name` (shipped, or from `directory`), checked against its recorded SHA-256
    and every start's game validated (ValueError, one line, on any other file); with `first`,
    only its first starts."""
    if first is not None and first < 1:
        raise ValueError(f"first must be a whole number >= 1, got {first}")
    path = suite_path(name, directory)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ValueError(f"suite file {str(path)!r} cannot be read: {err.strerror}") from None
    digest = hashlib.sha256(raw).hexdigest()
    if digest != SUITE_SHA256[name]:
        raise ValueError(
            f"suite file {str(path)!r} cannot be read: its SHA-256 is {digest[:12]}..., not the "
            f"{SUITE_SHA256[name][:12]}... of the shipped {name!r} suite (the file was edited)"
        )
    data = parse_json(raw, f"suite file {str(path)!r}")
    try:
        game = dict(data["game"])
        records = data["starts"]
        starts = tuple(
            SuiteStart(
                GameConfig(**{**game, **{k: float(r[k]) for k in START_PARAMETERS}}),
                (float(r["pursuer"][0]), float(r["pursuer"][1])),
                (float(r["evader"][0]), float(r["evader"][1])),
                float(r["tf_star"]),
                str(r["word"]),
                str(r["terminal"]),
            )
            for r in records[:first]
        )
        suite = Suite(str(data["name"]), int(data["version"]), str(data["description"]), starts)
    except (KeyError, IndexError, TypeError, ValueError) as err:
        raise ValueError(f"suite file {str(path)!r} cannot be read: {err}") from None
    if not starts:
        raise ValueError(f"suite file {str(path)!r} holds no starts")
    return suite


# --------------------------------------------------------------------------------------------
# Playing a suite


def play_suite(
    suite: Suite, pursuer: str, evaders: Sequence[str], seed: int = 0, progress: bool = False
) -> dict[str, list[EpisodeResult]]:
    """Every start of `suite` played by the pursuer spec against each evader spec, in the start's
    own game. Scripted players are made per start (the random evader seeded `seed` + k); a saved
    model is loaded once per game. `progress` shows a progress bar on stderr where it is a
    terminal."""
    models: dict[tuple[str, GameConfig], Any] = {}

    def player(spec: str, role: Role, config: GameConfig, k: int) -> Any:
        if not is_model_spec(spec):
            return make_player(spec, role, config, seed + k)
        if (spec, config) not in models:
            # A model trained on the game's parameters is handed this start's game's.
            models[spec, config] = seeing_game(make_player(spec, role, config, seed), spec, config)
        return models[spec, config]

    games: dict[GameConfig, raw_env] = {}
    results: dict[str, list[EpisodeResult]] = {e: [] for e in evaders}
    for k, start in enumerate(_progress(suite.starts, f"{suite.name}, {pursuer}", progress)):
        config = start.config
        if config not in games:
            games[config] = raw_env.from_config(config)
        game = games[config]
        chaser = player(pursuer, "pursuer", config, k)
        for name in evaders:
            results[name].append(
                play_episode(
                    game,
                    chaser,
                    player(name, "evader", config, k),
                    (start.pursuer, start.evader),
                    evader_name=name,
                )
            )
    return results


def _progress(starts: Sequence[SuiteStart], label: str, shown: bool) -> Any:
    """`starts`, behind a tqdm progress bar on stderr if `shown` and stderr is a terminal."""
    if not shown:
        return starts
    from tqdm import tqdm

    # disable=None: no bar where stderr is no terminal (a log file, a test's capture).
    return tqdm(starts, desc=label, unit="start", disable=None, leave=False)


def score(
    role: Role,
    spec: str,
    suite: Suite,
    opponents: Sequence[str] = (),
    seed: int = 0,
    progress: bool = False,
) -> dict[str, Any]:
    """The score card of the `role` player `spec` on `suite` (see the module docstring): the
    summaries of `training.evaluation.evaluate` per opponent, for a pursuer also of its per-start
    worst ("worst"), and every episode. `progress`: a progress bar per opponent (`play_suite`)."""
    horizon = max(s.config.horizon for s in suite.starts)
    card: dict[str, Any] = {
        "suite": suite.name,
        "version": suite.version,
        "starts": len(suite.starts),
        "role": role,
        "player": spec,
    }
    if role == "evader":
        pursuers = RECIPES[suite.name].pursuers
        per_pursuer = {p: play_suite(suite, p, [spec], seed, progress)[spec] for p in pursuers}
        card["opponents"] = list(pursuers)
        card["against"] = {p: summarize(rs, horizon) for p, rs in per_pursuer.items()}
        card["episodes"] = per_pursuer
    else:
        evaders = [*RECIPES[suite.name].evaders, *opponents]
        per_evader = play_suite(suite, spec, evaders, seed, progress)
        card["opponents"] = evaders
        card["worst"] = summarize(suite_results(per_evader), horizon)
        card["against"] = {e: summarize(rs, horizon) for e, rs in per_evader.items()}
        card["episodes"] = per_evader
    return card


# --------------------------------------------------------------------------------------------
# The score card as Markdown and JSON


def _markdown_row(label: str, block: dict[str, Any], keys: Sequence[str]) -> str:
    cells = [str(block["rated"]), *(cell(block[k], 0) for k in keys)]
    return "| " + " | ".join([label, *cells]) + " |"


def markdown(card: dict[str, Any], label: str) -> str:
    """The score card as a Markdown section: overall rows, then by word and terminal."""
    head = (
        f"### {label} ({card['role']}) on `{card['suite']}` v{card['version']}, "
        f"{card['starts']} starts"
    )
    lines = [head, ""]
    if card["role"] == "evader":
        keys = ["escape_rate", "mean_ratio", "median_ratio", "p95_ratio"]
        keys.append(share_key(EVADER_NEAR, False))
        lines += [
            "Ratio T / t_f*, lower is a better attack (1 the best against the analytic pursuer).",
            "",
            "| against | starts | escape rate | mean | median | 95th pct | <= 1.05 |",
            "|---|---|---|---|---|---|---|",
        ]
        for pursuer, summary in card["against"].items():
            lines.append(_markdown_row(f"{pursuer}", summary, keys))
        for pursuer, summary in card["against"].items():
            for word, block in summary["by_word"].items():
                lines.append(_markdown_row(f"{pursuer}: {word}", block, keys))
    else:
        keys = ["min_ratio", "p5_ratio", *(share_key(b, True) for b in PURSUER_NEAR)]
        over = ", ".join(card["opponents"])
        lines += [
            f"Per start the worst ratio T / t_f* over {over}; higher is better (the analytic "
            f"pursuer's is >= 1).",
            "",
            "| word / terminal | starts | worst | 5th pct | >= 0.9 | >= 0.95 |",
            "|---|---|---|---|---|---|",
            _markdown_row("all", card["worst"], keys),
        ]
        for word, block in card["worst"]["by_word"].items():
            lines.append(_markdown_row(word, block, keys))
    return "\n".join(lines) + "\n"


def card_json(card: dict[str, Any]) -> dict[str, Any]:
    """The card as strict JSON values (the episodes as `training.evaluation.evaluate` writes
    them)."""
    episodes = {n: [episode_json(e) for e in rs] for n, rs in card["episodes"].items()}
    return {**card, "episodes": episodes}


@dataclass
class BenchmarkArgs:
    """Score one pursuer or one evader on the shipped suites of starts (see the module doc)."""

    pursuer: Annotated[str | None, tyro.conf.arg(metavar="SPEC")] = None
    """A pursuer to score: analytic, analytic_feedback, star_seeking, or a saved model (.zip)."""
    evader: Annotated[str | None, tyro.conf.arg(metavar="SPEC")] = None
    """An evader to score: plan_aware, shadow_seeking, corner_rush, random, or a saved model."""
    suite: tuple[str, ...] = ("default",)
    """Suites to play: default, angles, speeds."""
    opponents: tuple[str, ...] = ()
    """With --pursuer: more evaders (saved models) besides the scripted suite."""
    seed: int = 0
    """Seed of the random evader (start k uses seed + k)."""
    first: Annotated[int | None, tyro.conf.arg(metavar="N")] = None
    """Play only the first this many starts of each suite: a quick look (the docs' scores are
    on whole suites)."""
    json: Annotated[Path | None, tyro.conf.arg(metavar="PATH")] = None
    """Where to write the score cards, with every episode, as JSON."""
    markdown: Annotated[Path | None, tyro.conf.arg(metavar="PATH")] = None
    """Where to write the score cards as Markdown."""
    progress: bool = True
    """Show a progress bar on stderr while the suites play (only where it is a terminal)."""

    def validate(self) -> None:
        """ValueError naming the first bad argument."""
        if (self.pursuer is None) == (self.evader is None):
            raise ValueError("give exactly one of --pursuer and --evader (the player to score)")
        if self.pursuer is not None:
            check_spec(self.pursuer, "pursuer")
        else:
            check_spec(self.evader, "evader")
            if self.opponents:
                raise ValueError("opponents are for --pursuer (an evader plays the analytic ones)")
        for spec in self.opponents:
            check_spec(spec, "evader")
        if not self.suite:
            raise ValueError("suite needs at least one of default, angles, speeds")
        for name in self.suite:
            suite_path(name)
        if self.first is not None and self.first < 1:
            raise ValueError(f"first must be a whole number >= 1, got {self.first}")
        for name in ("json", "markdown"):  # before the suites play, not after
            if getattr(self, name) is not None:
                check_output_file(getattr(self, name), name)


def main(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    args = parse(BenchmarkArgs, argv, __doc__)
    role: Role = "pursuer" if args.pursuer is not None else "evader"
    spec = args.pursuer if args.pursuer is not None else args.evader
    label = player_labels([spec])[spec]
    cards, sections = [], []
    try:
        for name in args.suite:
            suite = read_suite(name, first=args.first)
            card = score(role, spec, suite, args.opponents, args.seed, args.progress)
            cards.append(card)
            sections.append(markdown(card, label))
            print(sections[-1])
    except ValueError as err:
        fail(str(err))
    try:
        if args.markdown is not None:
            args.markdown.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomically(args.markdown, "\n".join(sections))
            print(f"wrote {args.markdown}")
        if args.json is not None:
            write_json([card_json(c) for c in cards], args.json)
            print(f"wrote {args.json}")
    except OSError as err:  # the disk filled (WriteError), or the folder went, meanwhile
        fail(str(err))
    return cards


if __name__ == "__main__":
    main()
