"""Score an outside policy on a suite task's fixed episodes, by the project's own evaluation.

An outside policy is a Python callable on PettingZoo observations, named `module:function`
(a module on the Python path or in the current directory) or `path/to/file.py:function`:

    def policy(observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        # observations["robot_i"]: (D,) float32, what `mh_mujoco.parallel_env(task)` gives robot i
        # returns {"robot_i": (5,) action in [0, 1] (no-op, left, right, down, up)} for every robot

It is called once per environment and real step. A callable with the attribute `batched = True`
is called once per step with every environment at once: `{"robot_i": (B, D)}` in, `{"robot_i":
(B, 5)}` out (for a network, one forward pass). A callable with a `reset()` method has it called
before each round of episodes. The episodes are the suite's (`mh_mujoco.suite`): the task's flat
real level (T real steps against the task goals, the PettingZoo adapter's setting), rounds of
min(64, episodes) environments, round r reset with seed 100000 + r, exactly as `mh-mujoco eval
TASK --policy heuristic` runs them; the figures are `mh_mujoco.evaluate.summarise`'s.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mh_mujoco.errors import UserError

ACTION_SIZE = 5
AGENT = "robot_{}"
"""PettingZoo's agent names (`mh_mujoco.pettingzoo`)."""


def load_callable(name: str) -> Callable:
    """The callable `module:function` or `FILE.py:function`; UserError (one line) otherwise."""
    module_name, _, attribute = name.rpartition(":")
    if not module_name or not attribute:
        raise UserError(
            f"--policy {name!r}: name a callable as module:function or FILE.py:function"
        )
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_file():
                raise UserError(f"--policy {name!r}: no file {path}")
            spec = importlib.util.spec_from_file_location(f"outside_policy_{path.stem}", path)
            module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
            spec.loader.exec_module(module)  # type: ignore[union-attr]
        else:
            if str(Path.cwd()) not in sys.path:
                sys.path.insert(0, str(Path.cwd()))
            module = importlib.import_module(module_name)
    except UserError:
        raise
    except Exception as exc:  # the user's module failed to import: say so in one line
        raise UserError(f"--policy {name!r}: cannot import {module_name}: {exc!r}") from None
    function = getattr(module, attribute, None)
    if not callable(function):
        raise UserError(f"--policy {name!r}: {module_name} has no callable {attribute!r}")
    return function


class CallablePolicy:
    """The `reset(env)` / `act(env)` policy of `mh_mujoco.evaluate.run_episodes` around an
    outside callable on PettingZoo observations (see the module docstring)."""

    def __init__(self, function: Callable, name: str = "policy"):
        self.function = function
        self.name = name
        self.batched = bool(getattr(function, "batched", False))

    def reset(self, env) -> None:
        reset = getattr(self.function, "reset", None)
        if callable(reset):
            reset()

    def act(self, env) -> np.ndarray:
        """(B, N, 5) actions of the callable for the env's real-level observation (B, N, D)."""
        obs = env.observe(0)
        agents = [AGENT.format(i) for i in range(env.num_robots)]
        if self.batched:
            out = self._call({agent: obs[:, i] for i, agent in enumerate(agents)})
            return np.stack(
                [self._action(out, agent, (env.num_envs, ACTION_SIZE)) for agent in agents], 1
            )
        actions = np.empty((env.num_envs, env.num_robots, ACTION_SIZE))
        for b in range(env.num_envs):
            out = self._call({agent: obs[b, i] for i, agent in enumerate(agents)})
            for i, agent in enumerate(agents):
                actions[b, i] = self._action(out, agent, (ACTION_SIZE,))
        return actions

    def _call(self, observations: dict[str, np.ndarray]):
        out = self.function(observations)
        if not isinstance(out, dict):
            raise UserError(
                f"{self.name} returned {type(out).__name__}; it returns a dict of one action per "
                f"agent ({', '.join(observations)})"
            )
        return out

    def _action(self, out: dict, agent: str, shape: tuple[int, ...]) -> np.ndarray:
        if agent not in out:
            raise UserError(f"{self.name} returned no action for {agent}; it returns one per agent")
        action = np.asarray(out[agent], dtype=np.float64)
        if action.shape != shape or not np.isfinite(action).all():
            raise UserError(
                f"{self.name} returned a {action.shape} action for {agent}; each is {shape}, "
                "finite values in [0, 1] (no-op, left, right, down, up)"
            )
        return action


def score_policy(
    task: str, function: Callable, episodes: int, name: str = "policy", *, validation=False
) -> dict:
    """`summarise`'s figures of `function` on the first `episodes` of the suite's evaluation
    episodes of `task` (with "task", "policy", "seed"); `validation`: on the validation
    episodes instead (reset seeds from `VALIDATION_SEED`), to choose a configuration on."""
    from mh_mujoco.env import make_env
    from mh_mujoco.evaluate import EVAL_SEED, VALIDATION_SEED, run_episodes, summarise
    from mh_mujoco.suite import EVAL_ROUND

    seed = VALIDATION_SEED if validation else EVAL_SEED
    env = make_env(task, num_envs=min(EVAL_ROUND, episodes), seed=seed, flat=True)
    summary = summarise(run_episodes(env, CallablePolicy(function, name), episodes, seed))
    return {"task": env.task.name, "policy": name, "seed": seed, **summary}
