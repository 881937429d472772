"""Batched networks: N actors (or N critics) as one module with the agents as a batch dimension.

Every layer holds a weight of shape `(A, out, in)` (nn.Linear's layout, per member) and a bias of
shape `(A, out, 1)`, where A is the number of members (agents). One forward pass is one
`torch.baddbmm` per layer for all members together, instead of a Python loop over A modules.

Activations are feature-major, `(A, features, S)` with the minibatch last: on CPU the narrow
layers (64 -> 5 logits, 64 -> 1 Q-value) and the softmax over 5 actions are 4-10x faster this
way than with `(A, S, features)`, and they are a large part of an update.

Exploration is Gumbel-softmax, as in the MADDPG reference code (openai/maddpg,
`SoftCategoricalPdType`): an actor outputs 5 logits; the exploring action is
`softmax(logits + gumbel_noise)` (temperature 1), the deterministic action `softmax(logits)`.
Both lie in [0, 1]^5 and sum to 1, which is what the environment expects.
"""

from __future__ import annotations

import math

import torch
from torch import nn

GUMBEL_EPS = 1e-20


class BatchedMLP(nn.Module):
    """A members' worth of MLPs with identical shapes evaluated as one batched op per layer.

    Args:
        members: A, the number of independent networks (agents).
        in_dim: input features of each member.
        out_dim: output features of each member.
        hidden_units: width of every hidden layer.
        hidden_layers: number of hidden ReLU layers (>= 0).
        generator: torch random generator for the initial weights (PyTorch's nn.Linear
            default: uniform in +-1/sqrt(in) for weight and bias).
        hidden_dtype: the dtype of the hidden layers' matmuls and activations (torch.bfloat16:
            `Profile.hidden_precision`); the output layer and the weights stay float32.
    """

    def __init__(
        self,
        members: int,
        in_dim: int,
        out_dim: int,
        hidden_units: int,
        hidden_layers: int,
        generator: torch.Generator | None = None,
        hidden_dtype: torch.dtype = torch.float32,
    ) -> None:
        super().__init__()
        self.hidden_dtype = hidden_dtype
        self.members = members
        self.in_dim = in_dim
        self.out_dim = out_dim
        dims = [in_dim] + [hidden_units] * hidden_layers + [out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(dims[:-1], dims[1:], strict=True):
            bound = 1.0 / math.sqrt(fan_in)
            weight = (torch.rand(members, fan_out, fan_in, generator=generator) * 2 - 1) * bound
            bias = (torch.rand(members, fan_out, 1, generator=generator) * 2 - 1) * bound
            self.weights.append(nn.Parameter(weight))
            self.biases.append(nn.Parameter(bias))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Evaluate every member (feature-major).

        Args:
            x: `(A, in, S)` one input per member; or `(G, in, S)` with G < A dividing A, one
                input shared by each run of A/G consecutive members (the centralised critics of
                one seed of a seed-stacked group); or `(in, S)` one input shared by all members
                (a centralised critic: the first layer is then one GEMM for all members).

        Returns:
            `(A, out, S)`.
        """
        return self.after_first_layer(self.first_layer(x), in_place=True)

    def first_layer(self, x: torch.Tensor) -> torch.Tensor:
        """The first layer's output before its activation, `(A, h, S)`, for the inputs that
        `forward` takes."""
        weight, bias, x = self._layer(0, x)
        members, fan_out, fan_in = weight.shape
        if x.dim() == 3 and x.shape[0] == 1 and members > 1:
            x = x[0]  # one input for all members: the 2-D case
        if x.dim() == 2:
            flat = torch.addmm(bias.reshape(members * fan_out, 1), weight.reshape(-1, fan_in), x)
            return flat.view(members, fan_out, -1)
        inputs = x.shape[0]
        if inputs == members:
            return torch.baddbmm(bias, weight, x)
        if members % inputs:
            raise ValueError(f"{inputs} inputs do not divide the {members} members")
        share = members // inputs
        flat = torch.baddbmm(
            bias.reshape(inputs, share * fan_out, 1), weight.reshape(inputs, -1, fan_in), x
        )
        return flat.view(members, fan_out, -1)

    def after_first_layer(
        self, pre_activation: torch.Tensor, in_place: bool = False
    ) -> torch.Tensor:
        """The network from the first layer's output on: pre_activation `(A, h, S)` (before its
        ReLU) -> `(A, out, S)`. Lets a caller compute the first layer its own way; `in_place`
        only where the caller does not keep `pre_activation` (baddbmm/addmm do not keep their
        output for backward)."""
        x = pre_activation
        for index in range(1, len(self.weights)):
            x = x.relu_() if in_place else torch.relu(x)
            weight, bias, x = self._layer(index, x)
            x = torch.baddbmm(bias, weight, x)
            in_place = True
        return x

    def _layer(self, index: int, x: torch.Tensor):
        """Layer `index`'s weight and bias, and its input, in the layer's dtype (hidden layers:
        `hidden_dtype`; the output layer float32)."""
        weight, bias = self.weights[index], self.biases[index]
        dtype = self.hidden_dtype if index < len(self.weights) - 1 else torch.float32
        if dtype != torch.float32:
            weight, bias = weight.to(dtype), bias.to(dtype)
        return weight, bias, x.to(dtype)

    def member_modules(self) -> list[nn.Sequential]:
        """The same networks as A separate `nn.Sequential` of `nn.Linear` (copies of the weights),
        for the naive-loop benchmark and equivalence tests."""
        modules = []
        last = len(self.weights) - 1
        for member in range(self.members):
            layers: list[nn.Module] = []
            for index, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
                linear = nn.Linear(weight.shape[2], weight.shape[1])
                with torch.no_grad():
                    linear.weight.copy_(weight[member])
                    linear.bias.copy_(bias[member, :, 0])
                layers.append(linear)
                if index < last:
                    layers.append(nn.ReLU())
            modules.append(nn.Sequential(*layers))
        return modules


class PooledCritic(nn.Module):
    """A centralised critic invariant to the order of the other robots (Deep Sets, Zaheer et
    al. 2017): `Q(x_self, mean_j phi(x_j))`, x_j = (o_j, a_j) of robot j, phi one shared ReLU
    layer, the mean over the N - 1 others, then the critic MLP on (x_self, the mean).

    It takes what a shared centralised critic takes (`maddpg.ActorCriticGroup.folded_input`):
    `(A, N D + N 5, R)`, rows the N observation slots then the N action slots of each
    column's own-first view, slot 0 its own robot. Members and dtypes as `BatchedMLP` (phi,
    a one-layer BatchedMLP, is its output layer: float32); every parameter's leading dimension
    is the members (seed stacking, per-member clipping and Adam treat it as a BatchedMLP's).
    """

    def __init__(
        self,
        members: int,
        num_agents: int,
        obs_dim: int,
        action_dim: int,
        hidden_units: int,
        hidden_layers: int,
        generator: torch.Generator | None = None,
        hidden_dtype: torch.dtype = torch.float32,
    ) -> None:
        super().__init__()
        if num_agents < 2:
            raise ValueError("a pooled critic needs at least 2 robots (one to pool)")
        self.members, self.num_agents = members, num_agents
        self.obs_dim, self.action_dim = obs_dim, action_dim
        slot = obs_dim + action_dim
        self.encoder = BatchedMLP(  # phi: one layer (its ReLU below), shared by every other
            members, slot, hidden_units, hidden_units, 0, generator, hidden_dtype
        )
        self.head = BatchedMLP(
            members, slot + hidden_units, 1, hidden_units, hidden_layers, generator, hidden_dtype
        )
        self.in_dim = num_agents * slot
        self.out_dim = 1

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """`(A, N D + N 5, R)` -> `(A, 1, R)`."""
        members, _, samples = x.shape
        n, d = self.num_agents, self.obs_dim
        obs = x[:, : n * d].view(members, n, d, samples)
        action = x[:, n * d :].view(members, n, self.action_dim, samples)
        slots = torch.cat((obs, action), dim=2)  # (A, N, D + 5, R)
        others = slots[:, 1:].permute(0, 2, 1, 3).reshape(members, -1, (n - 1) * samples)
        encoded = self.encoder(others).relu_().view(members, -1, n - 1, samples)
        return self.head(torch.cat((slots[:, 0], encoded.mean(dim=2)), dim=1))


def make_adam(params, lr: float) -> torch.optim.Adam:
    """torch's Adam on its fused kernel (`fused=True`): default betas and eps, no weight decay.
    One Adam over a batched network's parameters is N independent Adams (Adam is elementwise)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


class SeedAdam(torch.optim.Optimizer):
    """Adam (default betas and eps, no weight decay) over parameters stacked over S seeds,
    with one step count per seed: the leading dimension of every parameter is S runs of
    members, and seed s's slice steps exactly as its lone run's Adam would, its bias
    corrections by its own count. A seed-stacked group needs that: at the start of learning
    one seed's level can begin its updates a step before another's (`mhddpg`)."""

    def __init__(self, params, lr: float, seeds: int) -> None:
        super().__init__(params, dict(lr=lr, betas=(0.9, 0.999), eps=1e-8))
        self.seeds = seeds
        params = [p for group in self.param_groups for p in group["params"]]
        # While every seed has the same count (all but the first rounds of learning), one step
        # is torch's fused Adam over the same moments (the same arithmetic, one kernel).
        self.fused = make_adam(params, lr)
        for param in params:  # the state exists from the start, as zeros
            self.state[param] = {
                "step": torch.zeros(seeds),
                "exp_avg": torch.zeros_like(param),
                "exp_avg_sq": torch.zeros_like(param),
            }
            self.fused.state[param] = {
                "step": torch.zeros(()),
                "exp_avg": self.state[param]["exp_avg"],
                "exp_avg_sq": self.state[param]["exp_avg_sq"],
            }

    @torch.no_grad()
    def step(self, closure=None):  # noqa: D102 (torch.optim.Optimizer's)
        params = [p for group in self.param_groups for p in group["params"]]
        counts = self.state[params[0]]["step"]  # every parameter's counts are alike
        if bool((counts == counts[0]).all()):
            for param in params:
                self.fused.state[param]["step"].fill_(counts[0])
            self.fused.step()
            for param in params:
                self.state[param]["step"].add_(1)
            return None
        seeds = self.seeds
        for group in self.param_groups:
            beta1, beta2 = group["betas"]
            for param in group["params"]:
                if param.grad is None:
                    continue
                state = self.state[param]
                steps = state["step"].add_(1)
                grad = param.grad.view(seeds, -1)
                exp_avg = state["exp_avg"].view(seeds, -1)
                exp_avg_sq = state["exp_avg_sq"].view(seeds, -1)
                exp_avg.lerp_(grad, 1 - beta1)
                exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
                step_size = (group["lr"] / (1 - beta1**steps)).unsqueeze(1)
                correction2 = (1 - beta2**steps).sqrt_().unsqueeze(1)
                denom = (exp_avg_sq.sqrt() / correction2).add_(group["eps"])
                param.view(seeds, -1).sub_(exp_avg * step_size / denom)
        return None

    def load_state_dict(self, state_dict) -> None:  # noqa: D102 (keeps the fused one's moments)
        super().load_state_dict(state_dict)
        for param in self.state:
            self.fused.state[param]["exp_avg"] = self.state[param]["exp_avg"]
            self.fused.state[param]["exp_avg_sq"] = self.state[param]["exp_avg_sq"]


def load_adam_state(optimizer: torch.optim.Adam, state: dict) -> None:
    """Restore `optimizer` from its `state_dict()`, or from the state of the hand-written fused
    Adam that training used before 2026-12-20 (lists "exp_avg", "exp_avg_sq", "steps", one
    entry per parameter, and "lr"), so older run dirs still resume, to the same result."""
    if "exp_avg" in state:  # the former format: the same moments and step counts
        moments = zip(state["exp_avg"], state["exp_avg_sq"], state["steps"], strict=True)
        groups = optimizer.state_dict()["param_groups"]
        if len(groups) != 1 or len(groups[0]["params"]) != len(state["steps"]):
            raise ValueError("the optimiser state does not match the network's parameters")
        state = {
            "state": {
                index: {"step": step, "exp_avg": exp_avg, "exp_avg_sq": exp_avg_sq}
                for index, (exp_avg, exp_avg_sq, step) in enumerate(moments)
            },
            "param_groups": [{**groups[0], "lr": float(state["lr"])}],
        }
    optimizer.load_state_dict(state)


def gumbel_softmax(
    logits: torch.Tensor,
    generator: torch.Generator | None,
    dim: int = -1,
    uniform: torch.Tensor | None = None,
) -> torch.Tensor:
    """Exploring action: `softmax(logits - log(-log(u)))`, u ~ U(0, 1); differentiable in logits.

    Args:
        logits: the 5 action logits along `dim`, e.g. `(A, 5, S)` with dim=1.
        generator: the torch generator for the noise.
        dim: the action dimension.
        uniform: the draws u, shaped as logits (else drawn from `generator`).

    Returns:
        Same shape, in [0, 1], summing to 1 along `dim`.
    """
    if uniform is None:
        uniform = torch.rand(logits.shape, generator=generator, dtype=logits.dtype)
    noise = -torch.log(-torch.log(uniform + GUMBEL_EPS) + GUMBEL_EPS)
    return torch.softmax(logits + noise, dim=dim)


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging `target <- tau * source + (1 - tau) * target`, in place."""
    with torch.no_grad():
        target_params: list[torch.Tensor] = list(target.parameters())
        source_params: list[torch.Tensor] = list(source.parameters())
        torch._foreach_lerp_(target_params, source_params, tau)


def clip_grad_per_member(params: list[nn.Parameter], max_norm: float) -> None:
    """Clip each parameter's gradient to `max_norm` separately for each member (agent).

    This is the MADDPG reference's `clip_by_norm` on every variable of every agent; here a
    parameter of shape `(A, ...)` holds A agents' variables, so the norm is taken per slice.
    """
    for param in params:
        if param.grad is None:
            continue
        grad = param.grad
        norms = grad.flatten(1).norm(dim=1)
        scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
        grad.mul_(scale.view(-1, *([1] * (grad.dim() - 1))))


def cartesian_dim(obs_dim: int, rays: int = 0) -> int:
    """Width of `cartesian_features` of an env observation of width `obs_dim` that ends with
    `rays` values after its pairs (range readings, the heading: `TaskSpec.tail_columns`)."""
    return obs_dim + (obs_dim - 4 - rays)


def cartesian_features(obs: torch.Tensor, rays: int = 0) -> torch.Tensor:
    """Env observations `(..., D)` `[x, y, vx, vy, (d, a) pairs, R range readings]` ->
    `(..., cartesian_dim(D, R))`: the observation with `(d cos a, d sin a)` of every pair
    appended (same pair order); the last `rays` values (range readings, the heading) are
    left as they are."""
    pairs = obs[..., 4 : obs.shape[-1] - rays].unflatten(-1, (-1, 2))
    # contiguous copies: cos and sin of a strided view are ~10x slower here (the same values)
    distance, angle = pairs[..., 0].contiguous(), pairs[..., 1].contiguous()
    offsets = torch.stack((distance * torch.cos(angle), distance * torch.sin(angle)), -1)
    return torch.cat((obs, offsets.flatten(-2)), dim=-1)
