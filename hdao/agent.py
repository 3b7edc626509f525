"""One agent for flat PPO and HDAO: the networks, their optimisers, the observation
statistics, and HDAO's decision logic, batched over N environments.

The trainer samples from it (:meth:`HDAOAgent.sample_high`, :meth:`HDAOAgent.sample_low`)
and evaluates it (:meth:`HDAOAgent.act_deterministic`); both keep the high level's
bookkeeping in a :class:`HierState` advanced by :meth:`HDAOAgent.advance`.  The
controllers (:mod:`auvctl.hdao.policy`) run the same decision on exported weights, the
compiled ``hdao_decision`` as one scalar kernel (tested equal to this one).

The hierarchy (docs/hdao.md): every ``macro_steps`` decisions, or when the vehicle is
within ``subgoal_reached`` m of the subgoal's target, the high level picks a target
(NED, m; :func:`~auvctl.hdao.hierarchy.subgoal_target`) and a mode; each decision the
low level acts on the observation plus the remaining subgoal (yaw frame, / scale) and
the one-hot mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from auvctl.hdao.config import TrainConfig
from auvctl.hdao.hierarchy import (
    MODES,
    HierState,
    advance,
    begin_macro_step,
    low_level_context,
)
from auvctl.hdao.networks import Critic, GaussianActor, HighLevelActor
from auvctl.training.normalisation import RunningMeanStd

#: low-level context of HDAO: remaining subgoal (3) and one-hot mode (3)
CONTEXT_DIM = 3 + len(MODES)


@dataclass
class HighSample:
    """What the high level drew for the environments that needed it (torch -> numpy)."""

    g: np.ndarray  # (M, 3) raw subgoal (before tanh and scale), float32
    mode: np.ndarray  # (M,)
    logp: np.ndarray  # (M,) log-probability of (g, mode)
    value: np.ndarray  # (M,) high-level critic
    mode_entropy: np.ndarray  # (M,) entropy of the mode distribution


@dataclass
class LowSample:
    """What the low level drew for every environment."""

    action: torch.Tensor  # (N, 3) unclipped
    logp: torch.Tensor  # (N,)
    value: torch.Tensor  # (N,)
    entropy: np.ndarray  # (N,) of the action distribution


class HDAOAgent:
    """Networks and optimisers of ``cfg`` on an observation of ``obs_dim`` values; flat
    (``ppo``) unless ``cfg.hierarchical``.  Saved state is :meth:`modules`,
    :meth:`optimisers` and ``rms`` (the trainer's checkpoint lists them)."""

    def __init__(self, cfg: TrainConfig, obs_dim: int) -> None:
        self.cfg, self.obs_dim, self.hier = cfg, obs_dim, cfg.hierarchical
        self.scale = np.asarray(cfg.subgoal_scale, dtype=np.float64)
        self.low_in = obs_dim + (CONTEXT_DIM if self.hier else 0)
        self.actor = GaussianActor(
            self.low_in, 3, cfg.actor_hidden, cfg.log_std_bounds, cfg.log_std_init
        )
        self.critic = Critic(self.low_in, cfg.critic_hidden)
        self.opt_a = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, eps=1e-5)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr_critic, eps=1e-5)
        if self.hier:
            self.actor_h = HighLevelActor(
                obs_dim, 3, len(MODES), cfg.high_actor_hidden, cfg.log_std_bounds,
                cfg.log_std_init,
            )  # fmt: skip
            self.critic_h = Critic(obs_dim, cfg.high_critic_hidden)
            self.opt_ah = torch.optim.Adam(
                self.actor_h.parameters(), lr=cfg.lr_high_actor, eps=1e-5
            )
            self.opt_ch = torch.optim.Adam(
                self.critic_h.parameters(), lr=cfg.lr_high_critic, eps=1e-5
            )
        self.rms = RunningMeanStd(obs_dim)

    def modules(self) -> dict[str, torch.nn.Module]:
        """The networks by checkpoint name."""
        mods: dict[str, torch.nn.Module] = {"actor": self.actor, "critic": self.critic}
        if self.hier:
            mods.update({"actor_h": self.actor_h, "critic_h": self.critic_h})
        return mods

    def optimisers(self) -> dict[str, torch.optim.Optimizer]:
        """The optimisers by checkpoint name."""
        opts = {"opt_actor": self.opt_a, "opt_critic": self.opt_c}
        if self.hier:
            opts.update({"opt_actor_h": self.opt_ah, "opt_critic_h": self.opt_ch})
        return opts

    # ------------------------------------------------------- the hierarchy
    def set_subgoals(
        self,
        st: HierState,
        idx: np.ndarray,
        pos: np.ndarray,
        goal: np.ndarray,
        raw_g: np.ndarray,
        mode: np.ndarray,
    ) -> None:
        """:func:`~auvctl.hdao.hierarchy.begin_macro_step` with this agent's settings."""
        begin_macro_step(st, idx, pos, goal, raw_g, mode, self.scale, self.cfg.subgoal_lead)

    def low_input(self, obs: np.ndarray, st: HierState, x: np.ndarray) -> np.ndarray:
        """The low level's input (float32): the normalised observation, and for HDAO the
        :func:`~auvctl.hdao.hierarchy.low_level_context` (``x``: vehicle states (N, 12))."""
        if not self.hier:
            return obs.astype(np.float32)
        ctx = low_level_context(st, x, self.scale)
        return np.concatenate([obs, ctx], 1).astype(np.float32)

    def advance(self, st: HierState, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`~auvctl.hdao.hierarchy.advance` with this agent's settings."""
        return advance(st, pos, self.cfg.macro_steps, self.cfg.subgoal_reached)

    # --------------------------------------------------------- sampling
    @torch.no_grad()
    def sample_high(self, obs: np.ndarray) -> HighSample:
        """Draw subgoals and modes for normalised observations (M, obs_dim)."""
        ot = torch.from_numpy(obs)
        gm, gls, logits = self.actor_h(ot)
        g = gm + torch.exp(gls) * torch.randn_like(gm)
        dist = torch.distributions.Categorical(logits=logits)
        md = dist.sample()
        lp = GaussianActor.log_prob(gm, gls, g) + dist.log_prob(md)
        vh = self.critic_h(ot)
        return HighSample(g.numpy(), md.numpy(), lp.numpy(), vh.numpy(), dist.entropy().numpy())

    @torch.no_grad()
    def sample_low(self, x_in: np.ndarray) -> LowSample:
        """Draw actions for low-level inputs (N, low_in)."""
        ot = torch.from_numpy(x_in)
        mean, log_std = self.actor(ot)
        a = mean + torch.exp(log_std) * torch.randn_like(mean)
        logp = GaussianActor.log_prob(mean, log_std, a)
        return LowSample(a, logp, self.critic(ot), GaussianActor.entropy(log_std).numpy())

    @torch.no_grad()
    def value(self, x_in: np.ndarray) -> np.ndarray:
        """Low-level critic of inputs (N, low_in)."""
        return self.critic(torch.from_numpy(x_in)).numpy()

    @torch.no_grad()
    def value_high(self, obs: np.ndarray) -> np.ndarray:
        """High-level critic of normalised observations (M, obs_dim)."""
        return self.critic_h(torch.from_numpy(obs)).numpy()

    @torch.no_grad()
    def act_deterministic(
        self, raw_obs: np.ndarray, x: np.ndarray, goal: np.ndarray, st: HierState
    ) -> np.ndarray:
        """Deterministic actions (N, 3): mean subgoal, most likely mode, mean action.
        ``raw_obs`` (N, obs_dim) unnormalised; ``x`` vehicle states; ``goal`` (N, 3) NED m."""
        obs = self.rms.normalise(raw_obs.astype(np.float64)).astype(np.float32)
        if not self.hier:
            return self.actor(torch.from_numpy(obs))[0].numpy().astype(np.float64)
        if st.need.any():
            idx = np.flatnonzero(st.need)
            gm, _, logits = self.actor_h(torch.from_numpy(obs[idx]))
            raw_g = gm.numpy().astype(np.float64)
            self.set_subgoals(st, idx, x[idx][:, :3], goal[idx], raw_g, logits.argmax(-1).numpy())
        a = self.actor(torch.from_numpy(self.low_input(obs, st, x)))[0].numpy()
        return a.astype(np.float64)
