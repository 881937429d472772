"""Cells of results files (tools/reproduce.py, docs/results/) brought into the leaderboard.

`python tools/leaderboard.py collect --results FILE --task TASK --algo ALGO` takes a learner's
cell of a results file into docs/results/leaderboard.json when, and only when, it is what
`tools/leaderboard.py run` would have made: checked from the file's stored protocol and cell,

- the method: the algorithm, the profile, `--update-every` and the variant's `--set` changes of
  the profile give the same `Profile` as the leaderboard's configuration of that algorithm
  (`CONFIGS` of tools/leaderboard.py), and B (num_envs) is the leaderboard's;
- the task: the variant's `task.` / `reward.` changes (none, or changes that make the file's
  task the suite's one field for field) give the suite task's `task_fingerprint`;
- the budget: the protocol's episodes x the task's episode steps are the suite's frames;
- the evaluation: the suite's 200 episodes from seed 100000;
- the training commands the file stores (`trained_by` of a sweep's run dirs, or the written
  `commands` of a collected file): every `mh-mujoco train` among them trains that method on
  that task, the last up to the protocol's episodes.

A mismatch is one line naming what differs (UserError). The cell records where it came from
(`collected_from`: the file, its cell, its stored command, whether the file says its runs were
themselves collected or resumed, the commands checked, and where the file's scripted references
on the same episodes differ from the leaderboard's). A results file keeps per seed only success
at 0.1 m and coverage: the cell's `per_seed` holds those two, its `mean` every figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shlex
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.suite import (
    EVAL_EPISODES,
    FIGURES,
    FINGERPRINTS,
    SCORE,
    SUITE_VERSION,
    suite_task,
    task_fingerprint,
)

PER_SEED = {SCORE: "success_per_seed", "coverage": "coverage_per_seed"}
"""The figures a results file's cell gives per seed, and their keys there."""


def results_key(figure: str) -> str:
    """The key of a figure's mean over seeds in a results file's cell."""
    return figure if figure.endswith("_mean") else f"{figure}_mean"


class _CommandParser(argparse.ArgumentParser):
    def error(self, message: str):
        raise UserError(message)


def _train_parser() -> argparse.ArgumentParser:
    """The `mh-mujoco train` flags that decide what a run trains (every value as text: stored
    commands may hold placeholders such as `--seed S`)."""
    p = _CommandParser(add_help=False, allow_abbrev=False)
    p.add_argument("task", nargs="?")
    for flag in ("--algo", "--recipe", "--arena", "--episodes", "--profile", "--update-every"):
        p.add_argument(flag)
    p.add_argument("--set", action="append", default=[])
    p.add_argument("--resume", action="store_true")
    return p


def train_command(command: str, previous: dict | None) -> list[dict] | None:
    """The methods {task, algo, profile, update_every, sets, episodes, resume} a stored command
    trains: one for `mh-mujoco train`, one per cell for `tools/reproduce.py`; None for another
    command. A resume that omits a flag keeps the run's own, taken from `previous` (the command
    before it); a fresh start takes train's defaults."""
    tokens = shlex.split(command, comments=True)
    for i, word in enumerate(tokens):
        if word.endswith("reproduce.py"):
            return reproduce_cells(tokens[i + 1 :])
        if word.endswith("mh-mujoco") and tokens[i + 1 : i + 2] == ["train"]:
            return [train_cell(tokens[i + 2 :], previous)]
    return None


def train_cell(argv: list[str], previous: dict | None) -> dict:
    args, _ = _train_parser().parse_known_args(argv)
    inherit = previous if args.resume and previous is not None else {}
    sets = list(args.set) or list(inherit.get("sets", []))
    if args.arena:
        sets.append(f"task.arena={args.arena}")
    found: dict = {
        "task": args.task or inherit.get("task"),
        "algo": args.algo or inherit.get("algo"),
        "profile": args.profile or inherit.get("profile", None if args.resume else "paper"),
        "update_every": (
            int(args.update_every) if args.update_every else inherit.get("update_every")
        ),
        "sets": sets,
        "episodes": int(args.episodes) if args.episodes else None,
    }
    if args.recipe:
        from mh_mujoco.learn.recipes import get_recipe

        recipe = get_recipe(args.recipe)
        found.update(
            task=recipe.task,
            algo=recipe.algo,
            profile=args.profile or recipe.profile,
            update_every=recipe.update_every,
            sets=[*recipe.sets, *args.set],
            episodes=found["episodes"] or recipe.episodes,
        )
    return found


def reproduce_cells(argv: list[str]) -> list[dict]:
    """The methods of every cell a `tools/reproduce.py` command trains (its main table's task x
    algorithm, then its ablations)."""
    from mh_mujoco.learn.commands import ALGORITHM_NAMES
    from mh_mujoco.learn.sweep import PAPER_TASKS, variant_parts

    p = _CommandParser(add_help=False, allow_abbrev=False)
    p.add_argument("--tasks", default=",".join(PAPER_TASKS))
    p.add_argument("--algos", default=",".join(ALGORITHM_NAMES))
    p.add_argument("--episodes", default="15000")
    p.add_argument("--profile", default="paper")
    p.add_argument("--update-every")
    p.add_argument("--ablation", action="append", default=[])
    p.add_argument("--recipe")
    args, _ = p.parse_known_args(argv)
    if args.recipe:
        from mh_mujoco.learn.recipes import get_recipe

        recipe = get_recipe(args.recipe)
        pairs = [(recipe.task, recipe.variant)]
        profile, update_every = recipe.profile, recipe.update_every
        episodes = int(args.episodes) if "--episodes" in argv else recipe.episodes
    else:
        tasks = [t for t in args.tasks.split(",") if t]
        pairs = [(t, a) for t in tasks for a in args.algos.split(",") if a]
        profile, episodes = args.profile, int(args.episodes)
        update_every = int(args.update_every) if args.update_every else None
    pairs += [tuple(item.split(":", 1)) for item in args.ablation if ":" in item]
    return [
        {
            "task": task,
            "algo": variant_parts(variant)[0],
            "profile": profile,
            "update_every": update_every,
            "sets": variant_parts(variant)[1],
            "episodes": episodes,
        }
        for task, variant in pairs
    ]


def split_sets(sets: list[str]) -> tuple[dict, dict]:
    """(profile changes, task changes) of `--set` pairs: `task.` and `reward.` keys change the
    task, the others the profile."""
    from mh_mujoco.learn.overrides import REWARD_PREFIX, TASK_PREFIX, parse_overrides

    changes = parse_overrides(sets)
    task = {k: v for k, v in changes.items() if k.startswith((TASK_PREFIX, REWARD_PREFIX))}
    return {k: v for k, v in changes.items() if k not in task}, task


def resolved(task: str, suite: str, profile: str, update_every, sets: list[str]):
    """(Profile, fingerprint) that `train TASK --profile P --update-every U --set ...` trains,
    the fingerprint of the task under the suite task's name `suite`. UserError when a change
    does not apply."""
    from mh_mujoco.learn.overrides import apply_overrides
    from mh_mujoco.learn.profiles import PROFILES
    from mh_mujoco.task import load_task

    if profile not in PROFILES:
        raise UserError(f"profile {profile!r} is none of {', '.join(PROFILES)}")
    method, changes = split_sets(sets)
    if update_every is not None:
        method["update_every"] = update_every
    trained, spec = apply_overrides(PROFILES[profile], load_task(task), {**method, **changes})
    return trained, task_fingerprint(dataclasses.replace(spec, name=suite))


def _listed(changes: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in changes.items()) or "none"


def method_differences(found: dict, task: str, config: dict) -> list[str]:
    """What differs between a trained method {algo, task, profile, update_every, sets} and the
    leaderboard's `config` of its algorithm on suite task `task` ([] when nothing does)."""
    if found["algo"] != config["algo"]:
        return [f"algorithm {found['algo']}, the leaderboard's {config['algo']}"]
    named = []
    if found["profile"] != config["profile"]:
        named.append(f"profile {found['profile']}, the leaderboard's {config['profile']}")
    if found["update_every"] != config["update_every"]:
        named.append(
            f"--update-every {found['update_every']}, the leaderboard's {config['update_every']}"
        )
    have, want = split_sets(found["sets"])[0], split_sets(config["sets"])[0]
    if have != want:
        named.append(f"--set changes {_listed(have)}, the leaderboard's {_listed(want)}")
    try:
        mine = resolved(found["task"], task, found["profile"], found["update_every"], found["sets"])
    except UserError as exc:
        return named or [f"it does not resolve ({exc})"]
    ours = resolved(task, task, config["profile"], config["update_every"], config["sets"])
    differs = []
    if mine[1] != FINGERPRINTS[task]:
        changed = _listed(split_sets(found["sets"])[1])
        differs.append(f"task {found['task']} with changes {changed} is not {task} field for field")
    if mine[0] == ours[0]:  # the same Profile, however it is spelled
        return differs
    if not named:
        fields = [f.name for f in dataclasses.fields(mine[0])]
        names = [n for n in fields if getattr(mine[0], n) != getattr(ours[0], n)]
        named.append(f"profile fields {', '.join(names)}")
    return differs + named


def candidates(results: dict, task: str, algo: str) -> list[tuple[str, str, dict]]:
    """(section, variant, cell) of every cell of `algo` on `task`: the main table's, then the
    ablations'."""
    from mh_mujoco.learn.sweep import variant_parts

    found = []
    for section, cells in (("main", results.get(task)), ("ablations", None)):
        if section == "ablations":
            cells = results.get("ablations", {}).get(task)
        for variant, cell in (cells or {}).items():
            if variant_parts(variant)[0] == algo and isinstance(cell, dict):
                found.append((section, variant, cell))
    return found


def stored_commands(protocol: dict, task: str, variant: str, seeds: list[int]) -> list[str]:
    """The training commands a results file stores for a cell: its run dirs' `trained_by`
    entries (a sweep's file), else the protocol's written `commands` (a collected file)."""
    trained_by = protocol.get("trained_by") or {}
    folder = variant.replace(":", "+")
    entries = [trained_by.get(f"{task}/{folder}/s{seed}") for seed in seeds]
    if any(entries):
        return [e["command"] for entry in entries for e in entry or [] if e.get("command")]
    return [c for c in protocol.get("commands", []) if isinstance(c, str)]


def check_commands(commands: list[str], task: str, config: dict, episodes: int) -> list[str]:
    """The stored commands that train (`mh-mujoco train`, `tools/reproduce.py`), each checked
    to train the leaderboard's method on `task` (a reproduce command: one of its cells);
    UserError naming the first that does not, or when the last does not train to `episodes`."""
    checked, previous = [], None
    for command in commands:
        try:
            cells = train_command(command, previous)
        except (UserError, ValueError) as exc:
            raise UserError(f"cannot read its stored command `{command}` ({exc})") from None
        if cells is None:
            continue
        why = []
        for found in cells:
            if found["task"] is None or found["algo"] is None or found["profile"] is None:
                why.append("it names no task, --algo or --profile")
                continue
            why.append("; ".join(method_differences(found, task, config)))
            if not why[-1]:
                previous = found
                break
        else:
            raise UserError(f"its stored command `{command}` differs: {' | '.join(why)}")
        checked.append(command)
    if previous is not None and previous["episodes"] != episodes:
        raise UserError(
            f"its last stored training command trains to {previous['episodes']} episodes, its "
            f"protocol says {episodes}"
        )
    return checked


def reference_differences(results: dict, board: dict, task: str) -> dict:
    """{policy: {figure: [the file's, the leaderboard's]}} where the file's scripted references
    on `task` differ from the leaderboard's reference cells on the same episodes."""
    found = {}
    for policy, cell in board.get(task, {}).items():
        theirs = results.get("references", {}).get(task, {}).get(policy)
        if cell["source"] != "reference" or theirs is None:
            continue
        if cell["eval_episodes"] != EVAL_EPISODES:
            continue
        differs = {
            figure: [theirs[figure], cell["mean"][figure]]
            for figure in FIGURES
            if figure in theirs and not math.isclose(theirs[figure], cell["mean"][figure])
        }
        if differs:
            found[policy] = differs
    return found


def collect_cell(
    path: Path, *, name: str, task: str, config: dict, num_envs: int, board: dict, command: str
) -> dict:
    """The leaderboard cell of `config["algo"]` on suite task `task` from the results file at
    `path` (named `name` in the cell), checked as the module says; UserError naming what
    differs. `config` is the leaderboard's {algo, profile, update_every, sets, ...}, `board`
    the leaderboard (for its references), `command` the collecting command line."""
    from mh_mujoco.evaluate import EVAL_SEED
    from mh_mujoco.learn.sweep import variant_parts

    entry, algo = suite_task(task), config["algo"]
    try:
        results = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: not a readable results file ({exc})") from None
    protocol = results.get("protocol") if isinstance(results, dict) else None
    if not isinstance(protocol, dict):
        raise UserError(f"{path}: not a results file (no protocol; docs/FORMATS.md)")
    found = candidates(results, task, algo)
    if not found:
        raise UserError(f"{path} holds no {algo} cell on {task}")
    why, matching = [], []
    for section, variant, cell in found:
        method = {
            "task": task,
            "algo": algo,
            "profile": protocol.get("profile"),
            "update_every": protocol.get("update_every"),
            "sets": variant_parts(variant)[1],
        }
        differs = method_differences(method, task, config)
        why.append(f"{variant}: {'; '.join(differs)}")
        if not differs:
            matching.append((section, variant, cell))
    if not matching:
        raise UserError(f"{path}: no {algo} cell on {task} is the leaderboard's: {' | '.join(why)}")
    section, variant, cell = matching[0]
    where = f"{path} {task} / {variant}"
    steps = entry.spec().episode_steps
    episodes = protocol.get("episodes")
    if not isinstance(episodes, int):
        raise UserError(f"{where}: its protocol states no training episodes")
    if cell.get("episodes", episodes) != episodes:
        raise UserError(f"{where}: its episodes ({cell.get('episodes')}) are not its protocol's")
    if episodes * steps != entry.frames:
        raise UserError(
            f"{where}: {episodes:,} episodes x {steps} steps = {episodes * steps:,} frames; the "
            f"suite's budget of {task} is {entry.frames:,} ({entry.frames // steps:,} episodes)"
        )
    if protocol.get("num_envs") != num_envs:
        raise UserError(
            f"{where}: B (num_envs) {protocol.get('num_envs')}, the leaderboard's {num_envs}"
        )
    if (protocol.get("eval_episodes"), protocol.get("eval_seed")) != (EVAL_EPISODES, EVAL_SEED):
        raise UserError(
            f"{where}: evaluated on {protocol.get('eval_episodes')} episodes from seed "
            f"{protocol.get('eval_seed')}; the suite's are {EVAL_EPISODES} from {EVAL_SEED}"
        )
    seeds = protocol.get("seeds" if section == "main" else "ablation_seeds") or []
    lacking = [key for key in [*PER_SEED.values(), *map(results_key, FIGURES)] if key not in cell]
    if lacking:
        raise UserError(f"{where}: the cell lacks {', '.join(lacking)}")
    per_seed = {figure: [float(v) for v in cell[key]] for figure, key in PER_SEED.items()}
    if not (len(seeds) == cell.get("seeds") == len(per_seed[SCORE]) == len(per_seed["coverage"])):
        raise UserError(
            f"{where}: the cell holds {len(per_seed[SCORE])} seeds' figures, its protocol names "
            f"{len(seeds)} seeds"
        )
    mean = {figure: float(cell[results_key(figure)]) for figure in FIGURES}
    for figure, values in per_seed.items():
        if not math.isclose(sum(values) / len(values), mean[figure], abs_tol=1e-9):
            raise UserError(
                f"{where}: {PER_SEED[figure]} does not average to {results_key(figure)}"
            )
    commands = stored_commands(protocol, task, variant, seeds)
    checked = check_commands(commands, task, config, episodes)
    source = {
        "file": name,
        "section": section,
        "variant": variant,
        "seeds": list(seeds),
        "command": protocol.get("command"),
        "collected": bool(protocol.get("collected", False)),
        **({"collected_how": protocol["collected_how"]} if "collected_how" in protocol else {}),
        "training_commands": commands,
        "checked_commands": checked,
        "references_differ": reference_differences(results, board, task),
    }
    keep = ("profile", "update_every", "sets", "recipe", "variant")
    return {
        "source": "collected",
        "seeds": len(seeds),
        "frames": episodes * steps,
        "eval_episodes": EVAL_EPISODES,
        "eval_seed": EVAL_SEED,
        "suite_version": SUITE_VERSION,
        "fingerprint": FINGERPRINTS[task],
        "config": {**{k: config[k] for k in keep if k in config}, "num_envs": num_envs},
        "command": command,
        "mean": mean,
        "per_seed": per_seed,
        "train_wall_s_mean": cell.get("train_wall_s_mean"),
        "collected_from": source,
    }
