"""Recipes: each agrees with its results file; `mh-mujoco recipes`; `train --recipe NAME`."""

from __future__ import annotations

import csv
import dataclasses
import json
import shlex
import shutil
import subprocess
import sys

import numpy as np
import pytest

from mh_mujoco.cli import build_parser, main
from mh_mujoco.errors import UserError
from mh_mujoco.learn.recipes import RECIPES, get_recipe, recipe_row, recipe_train_fields
from mh_mujoco.task import REPO_ROOT

STABLE = {
    "low_nearest": ("spread_low_nearest", "mhddpg"),
    "mid_nearest_path": ("spread_mid_nearest_path", "mhddpg"),
    "high_nearest_path": ("spread_high_nearest_path", "mhddpg"),
    "arenas_nearest_path": ("spread_high_nearest_path_arenas", "mhddpg"),
    "arenas_nearest_path_30k": ("spread_high_nearest_path_arenas", "mhddpg"),
}
# low_nearest spelled out by hand, as a user would type it (not built from the recipe)
LOW_NEAREST_FLAGS = [
    "spread_low_nearest",
    "--algo",
    "mhddpg",
    "--profile",
    "strong",
    "--update-every",
    "16",
    "--set",
    "upper_noise_scale=0.1667",
    "--set",
    "hindsight_goals=final",
]
TINY = ["--episodes", "48", "--num-envs", "8", "--no-progress"]
"""48 episodes of B = 8: past the strong profile's learning_starts (1024 level-0 rows at 320
per round), so that updates run and hindsight goals change what the learner does."""


def _results(recipe) -> dict:
    return json.loads((REPO_ROOT / recipe.results).read_text())


def _cell(recipe) -> tuple[dict, list[int]]:
    """The recipe's cell in its results file, found from the file's own cell names, and the
    training seeds that file's protocol gives that kind of cell."""
    data = _results(recipe)
    cells = []
    for variant, cell in data.get("ablations", {}).get(recipe.task, {}).items():
        algo, _, changes = variant.partition(":")
        sets = tuple(pair for pair in changes.split(",") if pair)
        cells.append((algo, sets, cell, data["protocol"]["ablation_seeds"]))
    for algo, cell in data.get(recipe.task, {}).items():
        cells.append((algo, (), cell, data["protocol"]["seeds"]))
    found = [c for c in cells if c[:2] == (recipe.algo, recipe.sets)]
    assert len(found) == 1, f"{recipe.results}: cells {[c[:2] for c in cells]}"
    return found[0][2], found[0][3]


def _rows(run_dir) -> list[dict]:
    with (run_dir / "metrics.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        del row["wall_s"]
    return rows


# -- the recipes as data ---------------------------------------------------------------------
def test_the_stable_names_are_there():
    for name, (task, algo) in STABLE.items():
        recipe = get_recipe(name)
        assert (recipe.name, recipe.task, recipe.algo) == (name, task, algo)
        assert recipe.description and "\n" not in recipe.description


@pytest.mark.parametrize("name", list(RECIPES))
def test_recipe_agrees_with_its_results_files_protocol(name):
    recipe = RECIPES[name]
    assert recipe.results is not None and recipe.results.startswith("docs/results/")
    protocol = _results(recipe)["protocol"]
    cell, seeds = _cell(recipe)
    assert recipe.profile == protocol["profile"]
    assert recipe.update_every == protocol["update_every"]
    assert recipe.episodes == protocol["episodes"] == cell["episodes"]
    assert recipe.num_envs == protocol["num_envs"]
    assert list(recipe.seeds) == seeds and len(recipe.seeds) == cell["seeds"]


def _resolved(task: str, algo: str, profile: str, update_every, sets) -> tuple[dict, dict]:
    """The profile and task (its name left out) that `train` would run."""
    from mh_mujoco.learn.overrides import parse_overrides
    from mh_mujoco.learn.trainer import TrainConfig, resolve_profile
    from mh_mujoco.task import load_task

    config = TrainConfig(
        task=task,
        algo=algo,
        profile=profile,
        update_every=update_every,
        overrides=parse_overrides(list(sets)),
    )
    resolved_profile, spec = resolve_profile(config, load_task(task))
    return dataclasses.asdict(resolved_profile), {**spec.to_dict(), "name": None}


@pytest.mark.parametrize("name", list(RECIPES))
def test_recipe_trains_what_its_results_files_runs_trained(name):
    """The `mh-mujoco train` commands its results file lists (the runs were trained by hand,
    then collected) resolve to the recipe's profile and task (a command may name another task
    with `--set` changes that make it the recipe's)."""
    recipe = RECIPES[name]
    protocol = _results(recipe)["protocol"]
    if protocol.get("collected"):  # trained by hand, then collected: the commands it lists
        listed = protocol.get("commands", [])
    else:  # trained straight by the sweep: each run dir's own commands.jsonl lines
        assert protocol["command"].startswith("python tools/reproduce.py --recipe ")
        listed = [entry["command"] for runs in protocol["trained_by"].values() for entry in runs]
    commands = [
        shlex.split(command, comments=True)
        for command in listed
        if command.startswith("mh-mujoco train ")
    ]
    assert commands, f"{recipe.results} lists no train command"
    expected = _resolved(recipe.task, recipe.algo, recipe.profile, recipe.update_every, recipe.sets)
    episodes = []
    for words in commands:
        args = build_parser().parse_args(["0" if word == "S" else word for word in words[1:]])
        assert args.algo == recipe.algo
        profile = "paper" if args.profile is None else args.profile
        assert _resolved(args.task, args.algo, profile, args.update_every, args.set) == expected
        if not args.resume:  # a resume keeps the run's B; train's default is min(64, episodes)
            assert (args.num_envs or min(64, args.episodes)) == recipe.num_envs
        episodes.append(args.episodes)
    assert max(episodes) == recipe.episodes


@pytest.mark.parametrize("name", list(RECIPES))
def test_recipe_is_a_command_train_accepts(name):
    from mh_mujoco.learn.overrides import apply_overrides, parse_overrides
    from mh_mujoco.learn.profiles import PROFILES
    from mh_mujoco.task import load_task

    recipe = RECIPES[name]
    apply_overrides(PROFILES[recipe.profile], load_task(recipe.task), parse_overrides(recipe.sets))
    args = build_parser().parse_args(["train", *recipe.train_args(5, explicit=True)])
    assert (args.task, args.algo, args.profile, args.update_every) == (
        recipe.task,
        recipe.algo,
        recipe.profile,
        recipe.update_every,
    )
    assert (tuple(args.set), args.episodes, args.num_envs, args.seed) == (
        recipe.sets,
        recipe.episodes,
        recipe.num_envs,
        5,
    )
    args = build_parser().parse_args(["train", *recipe.train_args(5, out="r", episodes=32)])
    assert (args.recipe, args.seed, args.out, args.episodes, args.task) == (name, 5, "r", 32, None)


def test_unknown_recipe_names_the_known_ones(capsys):
    with pytest.raises(UserError, match="low_nearest"):
        get_recipe("nope")
    assert main(["train", "--recipe", "nope"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: unknown recipe 'nope'")
    assert all(name in lines[0] for name in RECIPES)


def test_repeating_the_recipes_own_values_changes_nothing():
    plain = dict(task=None, algo=None, profile=None, update_every=None, sets=[])
    same = dict(
        task="spread_low_nearest",
        algo="mhddpg",
        profile="strong",
        update_every=16,
        sets=["hindsight_goals=final", "upper_noise_scale=0.1667"],
    )
    budget = dict(episodes=None, num_envs=None, resume=False)
    assert recipe_train_fields("low_nearest", **plain, **budget) == recipe_train_fields(
        "low_nearest", **same, **budget
    )
    fields = recipe_train_fields("low_nearest", **plain, **budget)
    assert (fields["episodes"], fields["num_envs"], fields["recipe"]["changes"]) == (15000, 64, {})
    assert fields["overrides"] == {"upper_noise_scale": 0.1667, "hindsight_goals": "final"}
    small = recipe_train_fields("low_nearest", **plain, episodes=20, num_envs=None, resume=False)
    assert (small["num_envs"], small["recipe"]["changes"]) == (20, {"episodes": 20, "num_envs": 20})
    resumed = recipe_train_fields("low_nearest", **plain, episodes=None, num_envs=None, resume=True)
    assert resumed["num_envs"] is None  # a resume keeps the run's own B


# -- mh-mujoco recipes -----------------------------------------------------------------------
def test_recipes_json_lists_each_recipe_with_its_figure():
    result = subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", "recipes", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    rows = json.loads(result.stdout)["recipes"]
    assert [row["name"] for row in rows] == list(RECIPES)
    for row in rows:
        recipe = RECIPES[row["name"]]
        for key in ("task", "algo", "profile", "update_every", "episodes", "num_envs", "results"):
            assert row[key] == getattr(recipe, key)
        assert tuple(row["sets"]) == recipe.sets and tuple(row["seeds"]) == recipe.seeds
        cell, _ = _cell(recipe)
        assert row["success_rate_at_0.1m_mean"] == pytest.approx(np.mean(cell["success_per_seed"]))
        assert row["command"] == f"mh-mujoco train --recipe {recipe.name} --seed 0"
        assert all(f"--set {pair}" in row["explicit_command"] for pair in recipe.sets)


def test_recipes_text_lists_name_task_overrides_and_figure(capsys):
    assert main(["recipes"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    for recipe in RECIPES.values():
        cell, _ = _cell(recipe)
        (index,) = [i for i, line in enumerate(lines) if line.startswith(recipe.name + " ")]
        figure = f"{100 * np.mean(cell['success_per_seed']):.1f} %"
        assert lines[index].split()[1:4] == [recipe.task, recipe.algo, recipe.profile]
        assert lines[index].endswith(figure) and f"{recipe.episodes} episodes" in lines[index]
        flags = [f"--update-every {recipe.update_every}"] if recipe.update_every else []
        flags += [f"--set {pair}" for pair in recipe.sets]
        assert lines[index + 1].strip() == f"overrides: {' '.join(flags) or '(none)'}"
        assert lines[index + 2].strip() == f"results:   {recipe.results}"


def test_a_recipe_without_its_results_file_is_listed_without_a_figure(tmp_path):
    recipe = RECIPES["low_nearest"]
    row = recipe_row(recipe, root=tmp_path)  # an installed package has no docs/
    assert row["success_rate_at_0.1m_mean"] is None and row["name"] == "low_nearest"
    (tmp_path / recipe.results).parent.mkdir(parents=True)
    (tmp_path / recipe.results).write_text(json.dumps({"protocol": {}, "ablations": {}}))
    with pytest.raises(KeyError, match="no cell spread_low_nearest"):
        recipe.results_cell(root=tmp_path)


# -- train --recipe --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """low_nearest by name and spelled out, and spelled out without each of its --set."""
    root = tmp_path_factory.mktemp("recipe_runs")
    commands = {
        "recipe": ["--recipe", "low_nearest"],
        "explicit": LOW_NEAREST_FLAGS,
        "no_noise_scale": LOW_NEAREST_FLAGS[:7] + LOW_NEAREST_FLAGS[9:],
        "no_hindsight": LOW_NEAREST_FLAGS[:9],
    }
    for name, args in commands.items():
        assert main(["train", *args, *TINY, "--out", str(root / name)]) == 0, name
    return root


def test_recipe_run_records_its_recipe(runs):
    config = json.loads((runs / "recipe" / "config.json").read_text())
    assert config["recipe"] == "low_nearest"
    resolved = dict(config["recipe_resolved"])
    assert resolved.pop("changes") == {"episodes": 48, "num_envs": 8}
    assert resolved == json.loads(json.dumps(RECIPES["low_nearest"].to_dict()))
    assert "recipe" not in json.loads((runs / "explicit" / "config.json").read_text())


def test_recipe_run_is_the_explicit_command(runs):
    recipe = json.loads((runs / "recipe" / "config.json").read_text())
    explicit = json.loads((runs / "explicit" / "config.json").read_text())
    for key in ("task", "algo", "profile", "overrides", "seed", "num_envs", "flat"):
        assert recipe[key] == explicit[key], key
    assert explicit["profile"]["update_every"] == 16
    assert explicit["profile"]["upper_noise_scale"] == 0.1667
    assert explicit["profile"]["hindsight_goals"] == "final"
    assert _rows(runs / "recipe") == _rows(runs / "explicit")
    assert len(_rows(runs / "recipe")) == 48


@pytest.mark.parametrize("without", ["no_noise_scale", "no_hindsight"])
def test_each_override_changes_what_the_learner_does(runs, without):
    # the metrics comparison above would catch a recipe that lost one of its --set
    assert _rows(runs / without) != _rows(runs / "recipe")


def test_recipe_run_resumes_with_its_own_batch(runs, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(runs / "recipe", run)
    before = (run / "config.json").read_text()
    args = ["train", "--recipe", "low_nearest", "--resume", "--out", str(run)]
    assert main([*args, "--episodes", "56", "--no-progress"]) == 0
    rows = _rows(run)
    assert len(rows) == 56 and rows[:48] == _rows(runs / "recipe")
    assert (run / "config.json").read_text() == before


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["spread_low"], "trains task spread_low_nearest, not spread_low"),
        (["--algo", "maddpg"], "sets --algo mhddpg, not maddpg"),
        (["--profile", "paper"], "sets --profile strong, not paper"),
        (["--update-every", "64"], "sets --update-every 16, not 64"),
        (["--set", "hindsight_goals=off"], "sets hindsight_goals=final, not off"),
        (["--set", "twin_critics=False"], "does not set twin_critics"),
    ],
)
def test_a_flag_that_changes_the_recipe_is_refused(tmp_path, capsys, extra, message):
    out = tmp_path / "run"
    assert main(["train", "--recipe", "low_nearest", *extra, *TINY, "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --recipe low_nearest ")
    assert message in lines[0] and "mh-mujoco train spread_low_nearest --algo mhddpg" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("args", [[], ["spread_low"], ["--algo", "mhddpg"]])
def test_train_needs_a_task_and_algo_or_a_recipe(tmp_path, capsys, args):
    assert main(["train", *args, "--out", str(tmp_path / "run")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "TASK and --algo" in lines[0] and "--recipe NAME" in lines[0]
    assert not (tmp_path / "run").exists()
