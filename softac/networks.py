"""Chapter 4: the actor, and the twin soft Q-functions as one batched ensemble."""
from __future__ import annotations

import math

import torch
from torch import nn

from softac.distributions import LOG_STD_MAX, LOG_STD_MIN


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers with ReLU between them (none after the last)."""
    layers = []
    for i, (n_in, n_out) in enumerate(zip(sizes, sizes[1:])):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """obs: (B, obs_dim) -> mean, log_std: (B, act_dim), the pre-tanh Gaussian's parameters."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp([obs_dim, *hidden, 2 * act_dim])  # one head for both: mean and log_std

    def forward(self, obs):
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        # state-dependent log_std, clamped to a documented range (distributions.LOG_STD_MIN/MAX)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)


class EnsembleLinear(nn.Module):
    """E independent linear layers applied in one batched matmul.  x: (E, B, n_in) -> (E, B, n_out)"""

    def __init__(self, n_members: int, n_in: int, n_out: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n_members, n_in, n_out))
        self.bias = nn.Parameter(torch.empty(n_members, 1, n_out))
        bound = 1.0 / math.sqrt(n_in)  # the same initial distribution as each member's nn.Linear
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x):
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleCritic(nn.Module):
    """E soft Q-functions evaluated together.  obs: (B, obs_dim), act: (B, act_dim) -> q: (E, B)

    The twin critics of SAC are E = 2. Each member has its own weights; one bmm per layer runs both.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], n_members: int = 2):
        super().__init__()
        sizes = [obs_dim + act_dim, *hidden, 1]
        self.n_members = n_members
        self.layers = nn.ModuleList(EnsembleLinear(n_members, i, o) for i, o in zip(sizes, sizes[1:]))

    def forward(self, obs, act):
        x = torch.cat([obs, act], dim=-1).expand(self.n_members, -1, -1)  # a view: no copy per member
        for layer in self.layers[:-1]:
            x = torch.relu(layer(x))
        return self.layers[-1](x).squeeze(-1)  # (E, B): squeeze, so nothing broadcasts (B,) against (B, 1)
