"""The PPO update (clipped surrogate, separate actor and critic optimisers), as in
stable-baselines3's ``PPO.train`` and CleanRL's ``ppo_continuous_action.py``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

#: (surrogate loss, entropy, approximate KL) of one minibatch (indices)
PolicyLoss = Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor]]
#: the critic's loss of one minibatch (indices)
ValueLoss = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class PPOSettings:
    """What the update needs of a configuration (epochs, minibatch, clipping)."""

    epochs: int
    batch_size: int
    clip: float
    ent_coef: float
    max_grad_norm: float


def surrogate(
    logp: torch.Tensor, old_logp: torch.Tensor, adv: torch.Tensor, clip: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Clipped surrogate loss on minibatch-normalised advantages, and the approximate KL
    ``E[(r - 1) - log r]`` of the probability ratio r."""
    ratio = torch.exp(logp - old_logp)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8) if adv.numel() > 1 else adv
    pg = -torch.min(ratio * adv, torch.clamp(ratio, 1 - clip, 1 + clip) * adv).mean()
    with torch.no_grad():
        kl = ((ratio - 1) - torch.log(ratio)).mean()
    return pg, kl


def ppo_epochs(
    size: int,
    policy_loss: PolicyLoss,
    value_loss: ValueLoss,
    actor: torch.nn.Module,
    critic: torch.nn.Module,
    opt_a: torch.optim.Optimizer,
    opt_c: torch.optim.Optimizer,
    s: PPOSettings,
    rng: np.random.Generator,
) -> dict[str, float]:
    """``s.epochs`` passes over ``size`` samples in shuffled minibatches (order from
    ``rng``); one actor step and one critic step per minibatch.  Returns mean statistics."""
    stats = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "approx_kl": 0.0}
    n_mb = 0
    for _ in range(s.epochs):
        order = rng.permutation(size)
        for start in range(0, size, s.batch_size):
            mb = torch.from_numpy(order[start : start + s.batch_size])
            pg, ent, kl = policy_loss(mb)
            loss_a = pg - s.ent_coef * ent
            opt_a.zero_grad()
            loss_a.backward()
            torch.nn.utils.clip_grad_norm_(actor.parameters(), s.max_grad_norm)
            opt_a.step()
            loss_v = value_loss(mb)
            opt_c.zero_grad()
            loss_v.backward()
            torch.nn.utils.clip_grad_norm_(critic.parameters(), s.max_grad_norm)
            opt_c.step()
            stats["policy_loss"] += pg.item()
            stats["value_loss"] += loss_v.item()
            stats["entropy"] += ent.item()
            stats["approx_kl"] += kl.item()
            n_mb += 1
    return {k: v / max(n_mb, 1) for k, v in stats.items()}
