"""Actor and critic networks (ReLU MLPs; the actor's standard deviation depends on the state,
so its entropy carries a signal for the curiosity bonus of HDAO)."""

from __future__ import annotations

import math

import torch
from torch import nn


def mlp(sizes: tuple[int, ...]) -> nn.Sequential:
    """Linear-ReLU layers; no activation after the last."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class GaussianActor(nn.Module):
    """``mean, log_std = heads(body(obs))``; actions are sampled unbounded and clipped by
    the environment to [-1, 1]."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...],
        log_std_bounds: tuple[float, float],
    ) -> None:
        super().__init__()
        self.body = mlp((obs_dim, *hidden))
        self.relu = nn.ReLU()
        self.mean = nn.Linear(hidden[-1], act_dim)
        self.log_std = nn.Linear(hidden[-1], act_dim)
        self.lo, self.hi = log_std_bounds
        nn.init.orthogonal_(self.mean.weight, 0.01)
        nn.init.zeros_(self.mean.bias)
        nn.init.orthogonal_(self.log_std.weight, 0.01)
        nn.init.constant_(self.log_std.bias, -0.5)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.relu(self.body(obs))
        log_std = torch.clamp(self.log_std(h), self.lo, self.hi)
        return self.mean(h), log_std

    @staticmethod
    def log_prob(mean: torch.Tensor, log_std: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        var = torch.exp(2 * log_std)
        return (-((a - mean) ** 2) / (2 * var) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)

    @staticmethod
    def entropy(log_std: torch.Tensor) -> torch.Tensor:
        return (log_std + 0.5 * (1.0 + math.log(2 * math.pi))).sum(-1)


class Critic(nn.Module):
    """State value V(s)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = mlp((obs_dim, *hidden, 1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)
