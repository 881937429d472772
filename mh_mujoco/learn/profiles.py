"""Learner hyper-parameter profiles: `Profile` (one per run, the same for every level and
algorithm) and the named `PROFILES` (`--profile`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from mh_mujoco.errors import UserError
from mh_mujoco.fields import check_field_types

EXPLORATIONS = ("gumbel", "gaussian")
ACTION_HEADS = ("softmax", "tanh")
HINDSIGHT_GOALS = ("off", "final", "future")
HINDSIGHT_SUBGOALS = ("off", "final", "future")
UPPER_TRANSITIONS = ("plan", "achieved", "hindsight", "both")
HIDDEN_PRECISIONS = ("float32", "bfloat16")
POOLED_CRITICS = ("off", "top", "all")


class ProfileError(UserError):
    """A profile field of the wrong type or out of range (from --set, a recipe or a stored
    config.json alike); the message names the field and what is valid."""


FIELD_RANGES: dict[str, tuple[float, float, bool]] = {
    # name: (low, high, low included); every number must also be finite
    "hidden_layers": (1, 64, True),
    "hidden_units": (1, 65_536, True),
    "lr": (0, 1, False),
    "gamma": (0, 1, True),
    "tau": (0, 1, False),
    "batch_size": (1, 1 << 24, True),
    "buffer_capacity": (1, 1 << 34, True),
    "grad_clip": (0, math.inf, False),
    "update_every": (1, 1 << 34, True),
    "update_every_upper": (1, 1 << 34, True),
    "learning_starts": (0, 1 << 34, True),
    "actor_logit_reg": (0, math.inf, True),
    "exploration_std": (0, math.inf, False),
    "target_noise": (0, math.inf, True),
    "target_noise_clip": (0, math.inf, False),
    "policy_delay": (1, 1 << 20, True),
    "upper_noise_scale": (0, math.inf, False),
}
"""The valid range of every numeric Profile field."""


def _shown(bound: float) -> str:
    return f"{bound:,}" if isinstance(bound, int) else f"{bound:g}"


@dataclass(frozen=True, kw_only=True)
class Profile:
    """Learner hyper-parameters, identical for every level and algorithm of a run."""

    name: str
    """Profile name (a key of PROFILES)."""
    hidden_layers: int
    """Hidden ReLU layers of every actor and critic."""
    hidden_units: int = 64
    """Units per hidden layer."""
    lr: float = 1e-2
    """Adam learning rate of actors and critics."""
    gamma: float = 0.97
    """Discount factor of every level."""
    tau: float = 0.01
    """Polyak rate of the target networks."""
    batch_size: int = 1024
    """Minibatch rows per update (shared by the N agents of a level)."""
    buffer_capacity: int = 1_000_000
    """Replay rows per level."""
    grad_clip: float | None = None
    """Clip each gradient variable's norm per agent to this (None: no clipping)."""
    update_every: int = 512
    """Transitions added to a level's buffer between two update rounds of that level (with
    B parallel envs, one batched step adds B)."""
    update_every_upper: int | None = None
    """`update_every` of the abstract levels k > 0 of MH-DDPG (None: the same as level 0). A
    level k > 0 gets prod(H_0..H_{k-1}) times fewer transitions than level 0 (8x in the paper
    tasks), so with one `update_every` for all levels it also gets that many times fewer
    update rounds."""
    learning_starts: int = 1024
    """Rows a level's buffer must hold before that level is updated."""
    actor_logit_reg: float = 1e-3
    """Weight of mean(logits^2) in the actor loss (MADDPG reference)."""
    cartesian_inputs: bool = False
    """The learner's networks also see every (distance, angle) pair of an env observation as the
    Cartesian offset (d cos a, d sin a), appended (`nets.cartesian_features`, applied by
    `mhddpg.HierarchicalLearner`; the observation and the buffers stay as they are; a group
    built directly sees its inputs as given). A one-layer ReLU net needs many updates to learn
    the products d cos a from polar inputs, and the abstract level's large one-shot moves need
    exactly that offset."""
    actor_on_sample: bool = True
    """The actor loss evaluates Q at a Gumbel-softmax sample of the policy (MADDPG reference)
    instead of at the deterministic action softmax(logits) (the DDPG policy gradient, paper
    eq. for the actor update). Evaluation acts with softmax(logits)."""
    sample_target_actions: bool = False
    """Gumbel-sample the target policy's actions in the critic target (MADDPG reference)
    instead of the deterministic softmax(logits') (paper eq. 20)."""
    exploration: str = "gumbel"
    """Exploring actions while training: "gumbel" (a Gumbel-softmax sample of the logits, the
    MADDPG reference) or "gaussian" (softmax(logits) plus N(0, exploration_std) per output,
    clipped to [0, 1]: the DDPG paper's additive noise around the deterministic action)."""
    exploration_std: float = 0.1
    """Standard deviation of the "gaussian" exploration noise."""
    action_head: str = "softmax"
    """How an actor makes the env's 5 action values: "softmax" (MPE's: 5 logits, softmax; the
    command u = (right - left, up - down) then lies in the L1 ball) or "tanh": 2 outputs,
    u = tanh(z) in [-1, 1]^2, written as (0, max(-u_x, 0), max(u_x, 0), max(-u_y, 0),
    max(u_y, 0)), which the env reads back as exactly u. "tanh" explores with Gaussian noise
    of `exploration_std` on u (exploration must be "gaussian")."""
    twin_critics: bool = False
    """Two critics per agent; targets take the minimum of their target networks (TD3, Fujimoto
    et al. 2018; MATD3 for the multi-agent case). The actor follows the first critic."""
    target_noise: float = 0.0
    """TD3's target-policy smoothing: std of the Gaussian noise on the target policy's u in the
    critic target ("tanh" head only; 0: none)."""
    target_noise_clip: float = 0.5
    """The smoothing noise is clipped to +-this."""
    policy_delay: int = 1
    """Critic updates per actor (and target) update (TD3's delayed policy updates: 2)."""
    share_parameters: bool = False
    """One actor and one critic (one set of twins) for all N robots of a level, the robots
    being identical: robot i's inputs in its own-first order (a centralised critic sees
    o_i, o_{i+1}, ..., then a_i, a_{i+1}, ...), its rows added to the minibatch. False: the
    paper's N actor-critic pairs per level."""
    upper_noise_scale: float = 1.0
    """Multiplies `exploration_std`, `target_noise` and `target_noise_clip` at MH-DDPG's
    abstract levels k > 0 (1: the same noise at every level). The noise lives on the command
    u, and a full command moves an abstract robot mu_k / mu_0 times farther than a real one
    (6x at the top of the paper tasks: N(0, 0.3) on u is 0.36 m there, 0.06 m at level 0), so
    at 1 the top level explores and smooths its targets on a scale several times the 0.1 m
    success radius. `mu_0 / mu_k` (1/6 in the paper tasks) gives every level the same noise
    in metres. Needs exploration "gaussian"."""

    hindsight_goals: str = "off"
    """"final": the level that sees the task goals (MH-DDPG's top level, the flat learners'
    only level) also stores each training episode a second time with the goals replaced by
    where its robots ended (HER's "final" strategy, Andrychowicz et al. 2017; HAC's hindsight
    goal transitions, Levy et al. 2019): observations and rewards recomputed
    (`hindsight.relabel_goals`), the new goals in random order ("assigned": goal i where
    robot i ended), and only for episodes whose robots ended `min_goal_separation` apart, as
    the task's goals lie. "future": each step's row again with the goals replaced by where the
    robots were after a step drawn uniformly from that step to the episode's last, one draw
    per env and step (HER's "future" strategy with k = 1: as many extra rows as "final", at
    most, and more of them reaching their goals before the episode ends). The relabelled rows
    do not count toward `update_every`. Needs as many goals as robots. "off": none (the
    paper)."""

    hindsight_subgoals: str = "off"
    """"final": MH-DDPG's levels below the top (level 0 in a 2-level task) also store each
    segment of H_k steps a second time with every robot's subgoal replaced by where that robot
    ended the segment (HER's "final" strategy per segment, Andrychowicz et al. 2017; HAC's
    hindsight goal transitions at the lower levels, Levy et al. 2019). "future": each step's
    row again with every robot's subgoal replaced by where that robot was after a step drawn
    uniformly from that step to the segment's last, one draw per robot (HER's "future"
    strategy with k = 1, within the segment: as many extra rows as "final", more of them
    reaching their subgoal before the segment ends). Either way observations and rewards are
    recomputed (`hindsight.relabel_subgoals`), the contact penalty kept. The relabelled
    rows do not count toward `update_every`; they halve the history the buffer holds.
    Abstract levels that store where the level below got (`upper_transitions` other than
    "plan", in tasks of 3 or more levels) are not relabelled. "off": none (the paper)."""

    upper_transitions: str = "plan"
    """What MH-DDPG's abstract levels k > 0 store for each of their steps. "plan" (the paper):
    the step of their own kinematic robots, the next state and reward where the abstract
    robots moved. The others need `TaskSpec.anchor` (the level re-synced to the level below
    before each of its steps) and store, once the level below has run its segment, where the
    robots below actually got: "achieved": the action as taken, the next state and reward of
    the re-synced level (its critic learns what a command does with the level below as it
    is); "hindsight": the same next state and reward with the action replaced by the command
    that would have moved the abstract robots there (HAC's hindsight action transitions,
    Levy et al. 2019: the level learns as if the level below were perfect); "both": both
    rows, only the first counting toward `update_every`. "hindsight" and "both" write the
    command in the tanh head's encoding and need action_head "tanh"."""

    pooled_critic: str = "off"
    """A centralised critic that does not depend on the order of the other robots
    (`nets.PooledCritic`, Deep Sets): robot i's critic sees its own observation and action,
    and the mean of one shared ReLU layer over each other robot's (observation, action),
    instead of all of them concatenated in the own-first order. "top": at the level that sees
    the task goals (MH-DDPG's top level, the flat learners' only level); "all": at every
    level. Needs share_parameters (the own-first view) and centralised critics (not DDPG).
    "off" (the paper): the concatenated joint input."""

    hidden_precision: str = "float32"
    """The arithmetic of every network's hidden layers. "bfloat16": their matmuls take
    bfloat16 inputs (weights kept in float32 and rounded per use; products accumulated in
    float32 by oneDNN) and give bfloat16 activations, forward and backward, where a CPU with
    AVX-512 BF16 multiplies about 3.5x faster than in float32; each network's output layer
    (Q-values, action logits), the losses and the optimiser stay float32. "float32": all
    float32 (the paper)."""

    @staticmethod
    def from_dict(data) -> Profile:
        """A profile from a stored config.json's "profile" object: unknown keys, missing
        fields and bad values are a ProfileError (fields added since the run keep their
        defaults)."""
        if not isinstance(data, dict):
            raise ProfileError(f"a profile must be an object of fields, got {data!r}")
        known = {item.name for item in fields(Profile)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ProfileError(
                f"unknown profile field(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}"
            )
        if "name" not in data or "hidden_layers" not in data:
            raise ProfileError("a profile needs at least 'name' and 'hidden_layers'")
        return Profile(**data)

    def upper_level(self) -> Profile:
        """The profile of an abstract level k > 0: the noise scaled by `upper_noise_scale`."""
        if self.upper_noise_scale == 1.0:
            return self
        scale = self.upper_noise_scale
        return replace(
            self,
            exploration_std=self.exploration_std * scale,
            target_noise=self.target_noise * scale,
            target_noise_clip=self.target_noise_clip * scale,
        )

    def __post_init__(self) -> None:
        check_field_types(self, ProfileError)
        for name, (low, high, closed_low) in FIELD_RANGES.items():
            value = getattr(self, name)
            if value is None:
                continue
            if not (value >= low if closed_low else value > low) or value > high:
                if high == math.inf:
                    wanted = f"{'>=' if closed_low else '>'} {_shown(low)}"
                else:
                    wanted = f"in {'[' if closed_low else '('}{_shown(low)}, {_shown(high)}]"
                raise ProfileError(f"{name} must be {wanted}, got {value!r}")
        if self.exploration not in EXPLORATIONS:
            raise ProfileError(
                f"exploration must be one of {', '.join(EXPLORATIONS)}, got {self.exploration!r}"
            )
        if not self.exploration_std > 0:
            raise ProfileError(f"exploration_std must be > 0, got {self.exploration_std!r}")
        if self.action_head not in ACTION_HEADS:
            raise ProfileError(
                f"action_head must be one of {', '.join(ACTION_HEADS)}, got {self.action_head!r}"
            )
        if self.action_head == "tanh" and self.exploration != "gaussian":
            raise ProfileError("action_head 'tanh' explores with exploration='gaussian'")
        if self.target_noise < 0 or (self.target_noise > 0 and self.action_head != "tanh"):
            raise ProfileError("target_noise must be >= 0, and > 0 only with action_head 'tanh'")
        if not self.target_noise_clip > 0:
            raise ProfileError(f"target_noise_clip must be > 0, got {self.target_noise_clip!r}")
        if not (isinstance(self.policy_delay, int) and self.policy_delay >= 1):
            raise ProfileError(f"policy_delay must be an integer >= 1, got {self.policy_delay!r}")
        if self.hindsight_goals not in HINDSIGHT_GOALS:
            raise ProfileError(
                f"hindsight_goals must be one of {', '.join(HINDSIGHT_GOALS)}, "
                f"got {self.hindsight_goals!r}"
            )
        if self.hindsight_subgoals not in HINDSIGHT_SUBGOALS:
            raise ProfileError(
                f"hindsight_subgoals must be one of {', '.join(HINDSIGHT_SUBGOALS)}, "
                f"got {self.hindsight_subgoals!r}"
            )
        if self.upper_transitions not in UPPER_TRANSITIONS:
            raise ProfileError(
                f"upper_transitions must be one of {', '.join(UPPER_TRANSITIONS)}, "
                f"got {self.upper_transitions!r}"
            )
        if self.upper_transitions in ("hindsight", "both") and self.action_head != "tanh":
            raise ProfileError(
                f"upper_transitions {self.upper_transitions!r} writes hindsight commands in "
                "the tanh head's encoding: it needs action_head 'tanh'"
            )
        if self.hidden_precision not in HIDDEN_PRECISIONS:
            raise ProfileError(
                f"hidden_precision must be one of {', '.join(HIDDEN_PRECISIONS)}, "
                f"got {self.hidden_precision!r}"
            )
        if self.pooled_critic not in POOLED_CRITICS:
            raise ProfileError(
                f"pooled_critic must be one of {', '.join(POOLED_CRITICS)}, "
                f"got {self.pooled_critic!r}"
            )
        if self.pooled_critic != "off" and not self.share_parameters:
            raise ProfileError(
                "pooled_critic pools the other robots of the own-first view: it needs "
                "share_parameters=True"
            )
        if not self.upper_noise_scale > 0:
            raise ProfileError(f"upper_noise_scale must be > 0, got {self.upper_noise_scale!r}")
        if self.upper_noise_scale != 1.0 and self.exploration != "gaussian":
            raise ProfileError(
                "upper_noise_scale scales Gaussian noise: it needs exploration='gaussian'"
            )


PROFILES: dict[str, Profile] = {
    # Table I: 1 hidden layer of 64, lr 1e-2, gamma 0.97, minibatch 1024, tau 0.01. The rest is
    # not in Table I and was chosen by measurement with tools/experiments/tune_learn.py on the one-robot
    # easy task of tests/test_learn_learns.py (eval success, 64 episodes):
    # - update_every=64: one update round per batched step of B = 64 envs, i.e. Algorithm 1's
    #   one update per step of a level (per env: 1/64 of it). The former 512 (one round per 8
    #   real steps) left MH-DDPG at 0 % success; 64 costs ~8 ms per round of 3 agents.
    # - update_every_upper=2: the top level of the paper tasks gets 8x fewer transitions than
    #   level 0 (5 vs 40 per episode); with one round per 2 of its transitions it gets 4x the
    #   rounds of level 0. Its one-shot 1.2 m moves must end within 0.1 m of the goal, which
    #   needs that many updates (easy-task MH-DDPG success, 2560 episodes, seeds 0/1, with the
    #   two options below: 8 -> 3/37 %, 4 -> 77/58 %, 2 -> 91/78 %; None, i.e. 64 like level 0,
    #   without them: 0 % in 1280 episodes). Cost: per episode MH-DDPG then runs 2.5 top + 0.625
    #   level-0 rounds, 5x MADDPG's 0.625 (~8 ms per round of 3 agents).
    # - actor_on_sample=False: Algorithm 1 line 23 evaluates the critic at a_i = pi_i(o_i), the
    #   deterministic action the evaluation also uses (MH-DDPG easy success 11/9 % -> 44/47 %
    #   with it, at update_every=32, update_every_upper=4).
    # - cartesian_inputs=True: the networks also see the polar pairs as (dx, dy) (MADDPG easy
    #   success 81/66 % -> 98/100 % in 1280 episodes, seeds 0/1).
    # On spread_low (3 robots, all 3 goals within 0.1 m) no algorithm reaches success within
    # 15,000 episodes yet, with these or any schedule tried (coverage 5-16 %).
    "paper": Profile(
        name="paper",
        hidden_layers=1,
        gamma=0.97,
        update_every=64,
        update_every_upper=2,
        learning_starts=1024,
        actor_on_sample=False,
        cartesian_inputs=True,
    ),
    # Beyond Table I, for learning the 3-robot tasks (docs/RESULTS.md, "The configurations that
    # solve the tasks"; every field measured with tools/parts.py, see docs/LOG.md): TD3's twin
    # critics, target smoothing and delayed actor updates, a tanh head on u, two layers of
    # 128 at lr 1e-3, one network per level shared by the identical robots.
    "strong": Profile(
        name="strong",
        hidden_layers=2,
        hidden_units=128,
        lr=1e-3,
        gamma=0.97,
        tau=0.005,
        batch_size=256,
        update_every=64,
        update_every_upper=1,
        learning_starts=1024,
        actor_on_sample=False,
        cartesian_inputs=True,
        exploration="gaussian",
        exploration_std=0.3,
        action_head="tanh",
        twin_critics=True,
        target_noise=0.2,
        target_noise_clip=0.5,
        policy_delay=2,
        share_parameters=True,
    ),
    "maddpg-reference": Profile(
        name="maddpg-reference",
        hidden_layers=2,
        gamma=0.95,
        grad_clip=0.5,
        update_every=100,
        learning_starts=1024 * 25,
        sample_target_actions=True,
    ),
}
