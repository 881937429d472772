"""The bundled policies (assets/checkpoints/) and `mh-mujoco demo`, the README's main job.

A bundled policy must reproduce the figures it ships with (its eval.json): each figure must lie
in a band around the shipped one sized by its standard error (`band_misses`). Two checks:

- the shipped episodes (eval.json's seed) played again: only numerical drift separates them
  from the shipped eval, so every figure must lie within Z_SAME = 1 standard error of the
  shipped one. `test_the_bands_reject_random_weights_and_random_actions` checks that this band
  rejects fresh learners of the same algorithm and profile (random weights) and random
  actions, for every bundled policy. A change of the task's dynamics or rewards fails it too:
  the shipped figures are then no longer the code's, and eval.json must be re-made.
- other episodes (seed 7, the demo's): a two-sample band of Z_OTHER = 4 standard errors of the
  difference, so that the policy generalises to episodes it was not evaluated on. At 200
  episodes this band cannot separate every policy from random behaviour (spread_high_maddpg
  returns -313 against random actions' -321, under 3 standard errors apart), so it is not
  the check that rejects a broken checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from mh_mujoco.cli import main
from mh_mujoco.demo import CHECKPOINTS_DIR, DEFAULT_POLICY, DEMO_SEED, bundled_policies
from mh_mujoco.evaluate import REPORT_RADII, run_episodes, summarise
from mh_mujoco.learn.maddpg import Profile
from mh_mujoco.learn.mhddpg import make_learner
from mh_mujoco.learn.policy import GreedyPolicy, load_run_policy
from mh_mujoco.policies import RandomPolicy
from mh_mujoco.record import read_rollout
from mh_mujoco.task import TaskSpec, load_task, task_names

EXPECTED = [
    f"{task}_{algo}"
    for task in ("spread_low", "spread_mid", "spread_high")
    for algo in ("ddpg", "maddpg", "mhddpg")
]
BUNDLED = bundled_policies()
Z_SAME = 1.0  # the shipped episodes again: within 1 standard error of the shipped figure
Z_OTHER = 4.0  # other episodes: within 4 standard errors of the difference of two evals
RANDOM_WEIGHT_SEEDS = range(4)
SUCCESS_RADII = {"success_rate": None, **{f"success_rate_at_{r:.1f}m": r for r in REPORT_RADII}}


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def band_misses(
    shipped: dict, episodes: dict[str, np.ndarray], num_goals: int, same_episodes: bool
) -> list[str]:
    """The figures of `episodes` (`run_episodes` arrays) outside their band around `shipped`.

    Under the hypothesis that the episodes come from the shipped policy, the shipped figure's
    standard error is estimated from the episodes' spread (its return_std for the return), and
    on other episodes the episodes' own standard error adds to it. The band is Z_SAME (the same
    episodes: drift only) or Z_OTHER (others) of those, and never narrower than one episode's
    (one goal's, for coverage) share of the figure. Compared: the mean return, the median
    worst-goal distance (a distribution-free band of order statistics: the shipped median must
    lie between the episodes' 0.5 -+ dq quantiles), success rates and coverage; and, on the
    same episodes only, the mean collisions and obstacle hits (heavy-tailed counts, whose
    standard error a sample of 200 other episodes does not estimate reliably).
    """
    n, n_shipped = len(episodes["return"]), shipped["episodes"]
    z = Z_SAME if same_episodes else Z_OTHER
    other = 0.0 if same_episodes else 1.0
    misses = []

    def check(key, value, se_shipped, se_here, floor):
        tol = max(z * math.sqrt(se_shipped**2 + other * se_here**2), floor)
        if not abs(value - shipped[key]) <= tol + 1e-12:
            misses.append(f"{key} {value:.4g} vs shipped {shipped[key]:.4g} (band +-{tol:.3g})")

    ret = episodes["return"]
    check(
        "return_mean",
        ret.mean(),
        shipped["return_std"] / math.sqrt(n_shipped),
        ret.std() / math.sqrt(n),
        0.0,
    )
    cov = episodes["coverage"]
    se = cov.std()
    check(
        "coverage",
        cov.mean(),
        se / math.sqrt(n_shipped),
        se / math.sqrt(n),
        1 / (n_shipped * num_goals),
    )
    for key, radius in SUCCESS_RADII.items():
        if radius is None:
            hits = episodes["success"]
        else:
            hits = episodes["worst_goal_distance"] <= radius
        p = (hits.sum() + shipped[key] * n_shipped) / (n + n_shipped)
        sd = math.sqrt(p * (1 - p))
        check(key, hits.mean(), sd / math.sqrt(n_shipped), sd / math.sqrt(n), 1 / n_shipped)
    if same_episodes:
        for key, name in (
            ("collisions_mean", "collisions"),
            ("obstacle_hits_mean", "obstacle_hits"),
        ):
            x = episodes[name]
            check(key, x.mean(), x.std() / math.sqrt(n_shipped), 0.0, 1 / n_shipped)
    key = "worst_goal_distance_median_m"
    dq = z / 2 * math.sqrt(1 / n_shipped + other / n)  # the median's quantile standard error
    low, high = np.quantile(episodes["worst_goal_distance"], [max(0.5 - dq, 0), min(0.5 + dq, 1)])
    if not low <= shipped[key] <= high:
        misses.append(
            f"{key} {np.median(episodes['worst_goal_distance']):.4g} vs shipped "
            f"{shipped[key]:.4g} (band {low:.4g}..{high:.4g})"
        )
    return misses


def _shipped(name: str) -> tuple[dict, dict]:
    policy_dir = CHECKPOINTS_DIR / name
    return (
        json.loads((policy_dir / "config.json").read_text()),
        json.loads((policy_dir / "eval.json").read_text()),
    )


_BASELINE_CACHE: dict[tuple, dict[str, np.ndarray]] = {}


def _baseline_misses(name: str) -> dict[str, list[str]]:
    """`band_misses` on the shipped episodes of what a broken bundled policy would be: fresh
    learners of the same algorithm and profile (random weights) and uniform random actions at
    every level. Episodes of equal actors in equal envs are run once (DDPG's and MADDPG's fresh
    actors are the same)."""
    config, shipped = _shipped(name)
    n, seed = shipped["episodes"], shipped["seed"]
    loaded = load_run_policy(CHECKPOINTS_DIR / name, num_envs=min(64, n), seed=seed)
    env = loaded.env
    obs_dims = [env.obs_dim(k) for k in range(env.num_levels)]
    env_key = (json.dumps(config["task"], sort_keys=True), env.num_levels, n, seed)
    candidates = []
    for weight_seed in RANDOM_WEIGHT_SEEDS:
        learner = make_learner(
            loaded.algo,
            num_agents=env.num_robots,
            obs_dims=obs_dims,
            profile=Profile(**config["profile"]),
            generator=torch.Generator().manual_seed(weight_seed),
        )
        actors = tuple(
            (k, t.numpy().tobytes()) for k, t in learner.state_dict().items() if ".actor." in k
        )
        label = f"random weights (seed {weight_seed})"
        candidates.append((label, (actors, learner.cartesian), GreedyPolicy(learner)))
    candidates.append(("random actions", "random", RandomPolicy(np.random.default_rng(0))))
    misses = {}
    for label, key, policy in candidates:
        if (env_key, key) not in _BASELINE_CACHE:
            _BASELINE_CACHE[env_key, key] = run_episodes(env, policy, n, seed)
        episodes = _BASELINE_CACHE[env_key, key]
        misses[label] = band_misses(shipped, episodes, config["task"]["num_goals"], True)
    return misses


def test_every_paper_arena_has_maddpg_and_mhddpg():
    assert set(EXPECTED) <= set(BUNDLED)
    assert DEFAULT_POLICY in BUNDLED


def _named_task(config: dict) -> str:
    """The task a bundled run's name gives: the run's own task, or, for a run trained with
    `--set` overrides, the task file whose TaskSpec the run's resolved task equals."""
    trained = TaskSpec.from_dict(config["task"])
    for task_name in task_names():
        if dataclasses.replace(load_task(task_name), name=trained.name) == trained:
            if task_name != trained.name and not config.get("overrides"):
                continue  # two task files alike: a run without overrides is its own task's
            return task_name
    return trained.name


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_policy_reproduces_its_eval_on_the_shipped_episodes(name):
    config, shipped = _shipped(name)
    assert _named_task(config) + f"_{config['algo']}" == name
    assert shipped["episodes"] >= 200 and shipped["seed"] == 100_000
    n, seed = shipped["episodes"], shipped["seed"]
    loaded = load_run_policy(CHECKPOINTS_DIR / name, num_envs=min(64, n), seed=seed)
    episodes = run_episodes(loaded.env, loaded.policy, n, seed)
    misses = band_misses(shipped, episodes, config["task"]["num_goals"], same_episodes=True)
    policy_dir = CHECKPOINTS_DIR.relative_to(CHECKPOINTS_DIR.parents[1]) / name
    assert not misses, (
        f"{name}'s eval.json is not what this code gives on its episodes: {misses}. If the "
        "weights are right and the task's dynamics or rewards changed on purpose, re-make it: "
        f"mh-mujoco eval {policy_dir} --episodes {n} --seed {seed} --json > {policy_dir}/eval.json"
    )


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_policy_reproduces_its_eval_on_other_seeds(name, capsys):
    policy_dir = CHECKPOINTS_DIR / name
    config, shipped = _shipped(name)
    size = sum(p.stat().st_size for p in policy_dir.rglob("*") if p.is_file())
    assert size < 3_000_000  # weights and logs only (a replay buffer is hundreds of MB)
    n = shipped["episodes"]
    assert (
        main(["eval", str(policy_dir), "--episodes", str(n), "--seed", str(DEMO_SEED), "--json"])
        == 0
    )
    again = json.loads(capsys.readouterr().out)
    assert again["trained_episodes"] == shipped["trained_episodes"]
    loaded = load_run_policy(policy_dir, num_envs=min(64, n), seed=DEMO_SEED)
    episodes = run_episodes(loaded.env, loaded.policy, n, DEMO_SEED)
    assert {k: again[k] for k in summarise(episodes)} == summarise(episodes)  # those episodes
    assert band_misses(shipped, episodes, config["task"]["num_goals"], same_episodes=False) == []
    assert json.loads((policy_dir / "eval.json").read_text()) == shipped  # not rewritten


@pytest.mark.parametrize("name", BUNDLED)
def test_the_bands_reject_random_weights_and_random_actions(name):
    """The shipped-episodes check would fail if the checkpoint held random weights or the
    policy acted at random."""
    for label, misses in _baseline_misses(name).items():
        assert misses, f"{label} is within every band of {name}"


def test_demo_writes_rollouts_and_videos_and_says_how_to_view(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--episodes", "16"]) == 0
    printed = capsys.readouterr().out
    assert f"mh-mujoco view {out}" in printed
    for label in ("policy", "heuristic"):
        rollout = read_rollout(out / f"{label}.rollout.npz")
        assert rollout.num_episodes == 4
        assert (out / f"{label}.mp4").stat().st_size > 10_000
    assert main(["demo", "--out", str(out)]) == 2  # never over an earlier demo
    assert "not an empty directory" in capsys.readouterr().err
    assert main(["demo", "--policy", "no_such_policy"]) == 2
    assert "bundled:" in capsys.readouterr().err
