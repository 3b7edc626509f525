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
        log_std_init: float = -0.5,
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
        nn.init.constant_(self.log_std.bias, log_std_init)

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


class HighLevelActor(nn.Module):
    """HDAO's high level: a Gaussian over the (pre-tanh) subgoal and a categorical mode.

    ``forward`` returns (subgoal mean, subgoal log-std, mode logits); the subgoal applied is
    ``tanh(sample) * scale`` (the scale lives in the trainer's configuration).
    """

    def __init__(
        self,
        obs_dim: int,
        subgoal_dim: int,
        n_modes: int,
        hidden: tuple[int, ...],
        log_std_bounds: tuple[float, float],
        log_std_init: float = -0.5,
    ) -> None:
        super().__init__()
        self.gauss = GaussianActor(obs_dim, subgoal_dim, hidden, log_std_bounds, log_std_init)
        self.mode = nn.Linear(hidden[-1], n_modes)
        nn.init.orthogonal_(self.mode.weight, 0.01)
        nn.init.zeros_(self.mode.bias)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h = self.gauss.relu(self.gauss.body(obs))
        log_std = torch.clamp(self.gauss.log_std(h), self.gauss.lo, self.gauss.hi)
        return self.gauss.mean(h), log_std, self.mode(h)

    @staticmethod
    def mode_log_prob(logits: torch.Tensor, mode: torch.Tensor) -> torch.Tensor:
        return torch.log_softmax(logits, -1).gather(-1, mode.long().unsqueeze(-1)).squeeze(-1)

    @staticmethod
    def mode_entropy(logits: torch.Tensor) -> torch.Tensor:
        logp = torch.log_softmax(logits, -1)
        return -(logp.exp() * logp).sum(-1)
