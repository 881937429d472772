"""Recipes: the configurations that produced a result, as data (`mh-mujoco recipes`).

A recipe names a task, the learner, the profile, the `--update-every` and `--set` changes and
the budget (episodes, B, seeds) of one results file's cell. `mh-mujoco train --recipe NAME`
trains it, `Recipe.train_args` gives the `mh-mujoco train` argv of one seed, and the listing
reads its figure from its results file (the independent record: a test holds each recipe's
fields to that file's stored protocol).

`train --recipe NAME` takes the recipe's method as it is: TASK, `--algo`, `--profile`,
`--update-every` and `--set` may repeat the recipe's own values and are refused (exit 2) when
they differ (a variant trains without `--recipe`, with the flags that `mh-mujoco recipes`
prints). The budget is the user's: `--episodes` and `--num-envs` replace the recipe's, and the
run's config.json records what it changed ("recipe_resolved" -> "changes").

Importing this module does not import torch (the CLI's parser uses it).
"""

from __future__ import annotations

import dataclasses
import json
import shlex
from dataclasses import dataclass
from pathlib import Path

from mh_mujoco.errors import UserError
from mh_mujoco.task import REPO_ROOT

SUCCESS_KEY = "success_rate_at_0.1m_mean"
"""The figure a recipe is listed with: its results cell's success at 0.1 m, mean over seeds."""


@dataclass(frozen=True, kw_only=True)
class Recipe:
    """One named configuration: what `mh-mujoco train` needs to train it, and its budget."""

    name: str
    """Stable name (`train --recipe NAME`)."""
    description: str
    """One line: what the recipe is for."""
    task: str
    """Task name in tasks/."""
    algo: str
    """The learner: ddpg, maddpg or mhddpg."""
    profile: str
    """Hyper-parameter profile (a key of `learn.profiles.PROFILES`)."""
    sets: tuple[str, ...] = ()
    """`--set FIELD=VALUE` changes, in the order they are applied."""
    update_every: int | None = None
    """`--update-every` (None: the profile's)."""
    episodes: int
    """Training episodes per run (`--episodes`)."""
    num_envs: int
    """B, parallel envs (`--num-envs`)."""
    seeds: tuple[int, ...]
    """The training seeds its results file reports."""
    results: str | None = None
    """Its results file, relative to the repository root (None: no file yet)."""

    def __post_init__(self) -> None:
        for pair in self.sets:
            if "=" not in pair or pair.startswith("="):
                raise ValueError(f"recipe {self.name}: a set is FIELD=VALUE, got {pair!r}")
        if not (self.episodes >= 1 and self.num_envs >= 1 and self.seeds):
            raise ValueError(f"recipe {self.name}: episodes, num_envs and seeds are needed")

    @property
    def variant(self) -> str:
        """Its cell's name in a results file's "ablations": `ALGO` or `ALGO:FIELD=VALUE,...`."""
        return f"{self.algo}:{','.join(self.sets)}" if self.sets else self.algo

    def override_flags(self) -> list[str]:
        """Its changes of the profile and task as flags: --update-every, --set."""
        flags = [] if self.update_every is None else ["--update-every", str(self.update_every)]
        for pair in self.sets:
            flags += ["--set", pair]
        return flags

    def flags(self) -> list[str]:
        """The method as `mh-mujoco train` flags: --algo, --profile, --update-every, --set."""
        return ["--algo", self.algo, "--profile", self.profile, *self.override_flags()]

    def train_args(
        self,
        seed: int,
        *,
        out: str | Path | None = None,
        episodes: int | None = None,
        num_envs: int | None = None,
        explicit: bool = False,
    ) -> list[str]:
        """The `mh-mujoco train` argv (after `train`) of one seed of the recipe: `--recipe NAME`
        (so that the run's config.json records it), or with `explicit` the task and every
        flag spelled out. `episodes` and `num_envs` replace the recipe's budget."""
        episodes = self.episodes if episodes is None else episodes
        num_envs = self.num_envs if num_envs is None else num_envs
        if explicit:
            args = [self.task, *self.flags()]
            args += ["--episodes", str(episodes), "--num-envs", str(num_envs)]
        else:
            args = ["--recipe", self.name]
            if episodes != self.episodes:
                args += ["--episodes", str(episodes)]
            if num_envs != self.num_envs:
                args += ["--num-envs", str(num_envs)]
        args += ["--seed", str(seed)]
        if out is not None:
            args += ["--out", str(out)]
        return args

    def to_dict(self) -> dict:
        """Its fields as JSON-ready values (tuples as lists)."""
        return {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in dataclasses.asdict(self).items()
        }

    def results_cell(self, root: Path = REPO_ROOT) -> dict | None:
        """Its cell's summary in its results file (None when it has none, or the file is not
        there, as in an installed package without docs/). KeyError when the file does not
        hold the cell."""
        if self.results is None or not (root / self.results).is_file():
            return None
        data = json.loads((root / self.results).read_text())
        ablations = data.get("ablations", {}).get(self.task, {})
        if self.variant in ablations:
            return ablations[self.variant]
        if not self.sets and self.algo in data.get(self.task, {}):
            return data[self.task][self.algo]
        raise KeyError(f"{self.results} holds no cell {self.task} / {self.variant}")


HIGH_SETS = (
    "upper_noise_scale=0.1667",
    "hindsight_goals=final",
    "hindsight_subgoals=final",
    "reward.subgoal_bonus=3.0",
)
"""The `--set` changes of the high configuration, which the one policy trains across arenas."""

ARENAS = Recipe(
    name="arenas_nearest_path",
    description="the one policy: high_nearest_path's method trained across low, mid, high and warehouse",
    task="spread_high_nearest_path_arenas",
    algo="mhddpg",
    profile="strong",
    update_every=16,
    sets=HIGH_SETS,
    episodes=15_000,
    num_envs=64,
    seeds=(0, 1, 2),
    results="docs/results/arenas_nearest_path_15k.json",
)
"""The one-policy recipe; its longer-budget recipe differs in name, episodes and file alone."""

RECIPES: dict[str, Recipe] = {
    recipe.name: recipe
    for recipe in (
        Recipe(
            name="low_nearest",
            description="MH-DDPG, open arena, goals nearest-first; top-level noise / 6, hindsight goals",
            task="spread_low_nearest",
            algo="mhddpg",
            profile="strong",
            update_every=16,
            sets=("upper_noise_scale=0.1667", "hindsight_goals=final"),
            episodes=15_000,
            num_envs=64,
            seeds=(0, 1, 2),
            results="docs/results/top_levers_15k.json",
        ),
        Recipe(
            name="mid_nearest_path",
            description="MH-DDPG, mid arena, rays and the path view of subgoals; noise / 6, hindsight goals",
            task="spread_mid_nearest_path",
            algo="mhddpg",
            profile="strong",
            update_every=16,
            sets=("upper_noise_scale=0.1667", "hindsight_goals=final"),
            episodes=15_000,
            num_envs=64,
            seeds=(0, 1, 2),
            results="docs/results/path_mid_15k.json",
        ),
        Recipe(
            name="high_nearest_path",
            description="high_nearest_path: mid_nearest_path's method, plus hindsight subgoals and a subgoal bonus",
            task="spread_high_nearest_path",
            algo="mhddpg",
            profile="strong",
            update_every=16,
            sets=HIGH_SETS,
            episodes=15_000,
            num_envs=64,
            seeds=(0, 1, 2),
            results="docs/results/path_subbonus_high_15k.json",
        ),
        ARENAS,
        dataclasses.replace(
            ARENAS,
            name="arenas_nearest_path_30k",
            description="the one policy trained twice as long (30,000 episodes): what `mh-mujoco demo` plays",
            episodes=30_000,
            results="docs/results/arenas_nearest_path_30k.json",
        ),
        Recipe(
            name="low_nearest_maddpg",
            description="MADDPG (flat) on low_nearest's task, the strong profile unchanged",
            task="spread_low_nearest",
            algo="maddpg",
            profile="strong",
            episodes=15_000,
            num_envs=64,
            seeds=(0, 1, 2),
            results="docs/results/nearest_bonus_15k.json",
        ),
    )
}
"""The named recipes, by name."""


def get_recipe(name: str) -> Recipe:
    """The recipe `name`; UserError listing the known names."""
    try:
        return RECIPES[name]
    except KeyError:
        raise UserError(
            f"unknown recipe {name!r}; known recipes: {', '.join(RECIPES)} (`mh-mujoco recipes`)"
        ) from None


def recipe_row(recipe: Recipe, root: Path = REPO_ROOT) -> dict:
    """One recipe as `mh-mujoco recipes --json` lists it: its fields, the commands that train
    its seed 0, and its results cell's success at 0.1 m (None without a results file)."""
    cell = recipe.results_cell(root)
    figure = None if cell is None else cell.get(SUCCESS_KEY, cell.get("success_mean"))
    return {
        **recipe.to_dict(),
        "overrides": shlex.join(recipe.override_flags()),
        "command": shlex.join(["mh-mujoco", "train", *recipe.train_args(0)]),
        "explicit_command": shlex.join(
            ["mh-mujoco", "train", *recipe.train_args(0, explicit=True)]
        ),
        SUCCESS_KEY: figure,
        "success_rate_at_0.1m_per_seed": None if cell is None else cell.get("success_per_seed"),
        "results_seeds": None if cell is None else cell.get("seeds"),
    }


def _refuse(recipe: Recipe, what: str) -> None:
    variant = shlex.join(["mh-mujoco", "train", recipe.task, *recipe.flags()])
    raise UserError(
        f"--recipe {recipe.name} {what}; a variant of it trains without --recipe: {variant} ..."
    )


def recipe_train_fields(
    name: str,
    *,
    task: str | None,
    algo: str | None,
    profile: str | None,
    update_every: int | None,
    sets: list[str],
    episodes: int | None,
    num_envs: int | None,
    resume: bool,
) -> dict:
    """`train --recipe NAME`'s `TrainConfig` fields from the flags given (None: not given):
    task, algo, profile, update_every, overrides, episodes, num_envs and recipe (what
    config.json records). UserError when a flag changes the recipe's method."""
    from mh_mujoco.learn.overrides import parse_overrides

    recipe = get_recipe(name)
    if task is not None and task != recipe.task:
        _refuse(recipe, f"trains task {recipe.task}, not {task}")
    for flag, given, own in (
        ("--algo", algo, recipe.algo),
        ("--profile", profile, recipe.profile),
        ("--update-every", update_every, recipe.update_every),
    ):
        if given is not None and given != own:
            _refuse(recipe, f"sets {flag} {own}, not {given}")
    overrides = parse_overrides(list(recipe.sets))
    for key, value in parse_overrides(sets).items():
        if key not in overrides:
            _refuse(recipe, f"does not set {key}")
        if overrides[key] != value or isinstance(value, bool) != isinstance(overrides[key], bool):
            _refuse(recipe, f"sets {key}={overrides[key]}, not {value}")
    episodes = recipe.episodes if episodes is None else episodes
    if num_envs is None and not resume:  # a resume keeps the run's own B
        num_envs = min(recipe.num_envs, episodes) if isinstance(episodes, int) else None
    changes = {
        key: value
        for key, value in (("episodes", episodes), ("num_envs", num_envs))
        if value is not None and value != getattr(recipe, key)
    }
    return {
        "task": recipe.task,
        "algo": recipe.algo,
        "profile": recipe.profile,
        "update_every": recipe.update_every,
        "overrides": overrides,
        "episodes": episodes,
        "num_envs": num_envs,
        "recipe": {**recipe.to_dict(), "changes": changes},
    }
