"""Rollout storage of on-policy training, in the manner of stable-baselines3's
``RolloutBuffer``: a fixed-length buffer of per-decision transitions for N environments in
lockstep, and a buffer of variable-length (semi-Markov) transitions such as the macro steps
of a hierarchical policy.  Both end in :func:`smdp_gae`.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def smdp_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    discounts: np.ndarray,
    terminal: np.ndarray,
    chain: np.ndarray,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """GAE over one environment's sequence of (macro) transitions, oldest first (arrays
    (K,) or, for K steps of N environments in lockstep, (K, N)).

    Transition k earns ``rewards[k]`` (already the discounted sum over its ``tau_k`` steps),
    starts in a state of value ``values[k]`` and ends in one of value ``next_values[k]``;
    ``discounts[k] = gamma ** tau_k``.  ``terminal[k]``: the episode ended there (no
    bootstrap).  ``chain[k]``: transition k+1 continues from where k ended (False at
    episode ends, truncations and the last transition), so advantages do not leak across.

    ``delta_k = R_k + gamma^tau_k (1 - terminal_k) V'_k - V_k``,
    ``A_k = delta_k + lam gamma^tau_k chain_k A_{k+1}``.  Returns (advantages, returns).
    With ``tau = 1`` everywhere it is ordinary GAE.
    """
    r = np.asarray(rewards, dtype=np.float64)
    adv = np.zeros_like(r)
    a_next = np.zeros(r.shape[1:])
    for k in range(r.shape[0] - 1, -1, -1):
        delta = r[k] + discounts[k] * (1.0 - terminal[k]) * next_values[k] - values[k]
        a_next = delta + lam * discounts[k] * chain[k] * a_next
        adv[k] = a_next
    return adv, adv + np.asarray(values, dtype=np.float64)


class RolloutBuffer:
    """``t_len`` decisions of ``n`` environments: inputs, actions, log-probabilities, values,
    rewards (scaled, with any bootstrap already folded in) and episode/segment ends."""

    def __init__(self, t_len: int, n: int, obs_dim: int, act_dim: int) -> None:
        self.obs = np.zeros((t_len, n, obs_dim), np.float32)
        self.act = np.zeros((t_len, n, act_dim), np.float32)
        self.logp = np.zeros((t_len, n), np.float32)
        self.rew = np.zeros((t_len, n), np.float64)
        self.done = np.zeros((t_len, n), np.float64)
        self.val = np.zeros((t_len, n), np.float64)
        self.episode_end = np.zeros((t_len, n), bool)

    def add(
        self,
        t: int,
        obs: np.ndarray,
        act: np.ndarray,
        logp: np.ndarray,
        value: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        episode_end: np.ndarray | None = None,
    ) -> None:
        """Decision ``t`` of every environment; ``done``: no advantage flows past it;
        ``episode_end`` (default ``done``): the environment's episode ended there."""
        self.obs[t], self.act[t], self.logp[t], self.val[t] = obs, act, logp, value
        self.rew[t] = reward
        self.done[t] = done
        self.episode_end[t] = done if episode_end is None else episode_end

    def next_index(self) -> np.ndarray:
        """For each flat sample, the flat index of the same environment's next decision in
        this rollout, or -1 (the episode ended there, or the rollout did)."""
        t_len, n = self.rew.shape
        nxt = np.arange(t_len * n).reshape(t_len, n) + n
        nxt[-1] = -1
        nxt[self.episode_end] = -1
        return nxt.ravel()

    def batch(self, last_value: np.ndarray, gamma: float, lam: float) -> dict[str, np.ndarray]:
        """Flat training batch with GAE advantages and returns (``last_value``: V of the
        state after the last decision, (n,))."""
        next_v = np.concatenate([self.val[1:], last_value[None].astype(np.float64)])
        adv, ret = smdp_gae(
            self.rew,
            self.val,
            next_v,
            np.full_like(self.rew, gamma),
            self.done,
            1.0 - self.done,
            lam,
        )
        return {
            "obs": self.obs.reshape(-1, self.obs.shape[-1]),
            "act": self.act.reshape(-1, self.act.shape[-1]),
            "logp": self.logp.ravel(),
            "adv": adv.astype(np.float32).ravel(),
            "ret": ret.astype(np.float32).ravel(),
        }


#: the fields of one macro transition, in the batch :meth:`MacroBuffer.batch` returns
MACRO_FIELDS = ("obs", "g", "mode", "logp", "adv", "ret")


class MacroBuffer:
    """Semi-Markov transitions of ``n`` environments (a hierarchical policy's high level).

    One transition per environment is open at a time: :meth:`open` starts it,
    :meth:`accumulate` adds each step's reward (discounted within the transition),
    :meth:`close` stores it with the value it ends in.
    """

    def __init__(self, n: int, obs_dim: int, act_dim: int) -> None:
        self.obs = np.zeros((n, obs_dim), np.float32)
        self.g = np.zeros((n, act_dim), np.float32)
        self.mode = np.zeros(n, np.int64)
        self.logp = np.zeros(n)
        self.v = np.zeros(n)
        self.R = np.zeros(n)
        self.disc = np.ones(n)
        self.entropy = np.zeros(n)  # of the mode's distribution (the curiosity bonus)
        self.closed: list[list[dict[str, Any]]] = [[] for _ in range(n)]

    def open(
        self,
        idx: np.ndarray,
        obs: np.ndarray,
        g: np.ndarray,
        mode: np.ndarray,
        logp: np.ndarray,
        value: np.ndarray,
        entropy: np.ndarray,
        reward0: np.ndarray,
    ) -> None:
        """Start a transition in environments ``idx``; ``reward0`` is earned at once."""
        self.obs[idx], self.g[idx], self.mode[idx] = obs, g, mode
        self.logp[idx], self.v[idx] = logp, value
        self.R[idx] = reward0
        self.disc[idx] = 1.0
        self.entropy[idx] = entropy

    def accumulate(self, reward: np.ndarray, gamma: float) -> None:
        """Add one step's reward to every open transition."""
        self.R += self.disc * reward
        self.disc *= gamma

    def close(
        self,
        idx: np.ndarray,
        next_v: np.ndarray,
        terminal: np.ndarray,
        chain: np.ndarray,
        reward_scale: float,
    ) -> None:
        """End the transitions of ``idx`` in states of value ``next_v``."""
        for m, i in enumerate(idx):
            self.closed[i].append(
                {
                    "obs": self.obs[i].copy(),
                    "g": self.g[i].copy(),
                    "mode": int(self.mode[i]),
                    "logp": float(self.logp[i]),
                    "v": float(self.v[i]),
                    "R": float(reward_scale * self.R[i]),
                    "disc": float(self.disc[i]),
                    "next_v": float(next_v[m]),
                    "terminal": float(terminal[m]),
                    "chain": float(chain[m]),
                }
            )

    def batch(self, lam: float) -> dict[str, np.ndarray]:
        """SMDP advantages per environment, then one flat batch (:data:`MACRO_FIELDS`)."""
        cols: dict[str, list[Any]] = {k: [] for k in MACRO_FIELDS}
        for seq in self.closed:
            if not seq:
                continue
            adv, ret = smdp_gae(
                np.array([h["R"] for h in seq]),
                np.array([h["v"] for h in seq]),
                np.array([h["next_v"] for h in seq]),
                np.array([h["disc"] for h in seq]),
                np.array([h["terminal"] for h in seq]),
                np.array([h["chain"] for h in seq]),
                lam,
            )
            for h, a_k, r_k in zip(seq, adv, ret, strict=True):
                for k in ("obs", "g", "mode", "logp"):
                    cols[k].append(h[k])
                cols["adv"].append(a_k)
                cols["ret"].append(r_k)
        dtypes = {"mode": np.int64}
        return {k: np.asarray(cols[k], dtypes.get(k, np.float32)) for k in MACRO_FIELDS}
