"""Controllers that run trained policies with numpy (no torch at decision time).

:class:`PolicyController` runs a flat policy (``ppo``); :class:`HDAOController` the two
levels of HDAO and its variants.  Both hold each decision for the ``action_repeat``
environment steps the policy was trained with, and take the deterministic action (mean
subgoal and action, most likely mode).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from auvctl.control.base import Controller
from auvctl.hdao.config import TrainConfig
from auvctl.hdao.hierarchy import MODES
from auvctl.kernels import njit
from auvctl.training.checkpoint import CheckpointError
from auvctl.training.inference import (
    NumpyMLP,
    ObservationNormaliser,
    clipped_action,
    dense_chain,
    normalise_into,
    policy_decision,
)
from auvctl.training.validate import (
    as_list,
    check_count,
    check_layers,
    check_mlp,
    check_rms,
    open_policy,
    policy_env,
    policy_identity,
    policy_observation_size,
)


def _head_mlp(tensors: dict[str, np.ndarray], prefix: str, heads: list[str]) -> NumpyMLP:
    """The body layers of ``prefix`` then the named heads stacked into one output layer."""
    body = NumpyMLP.from_state_dict(tensors, prefix + "body.")
    w = np.concatenate([tensors[f"{h}.weight"] for h in heads])
    b = np.concatenate([tensors[f"{h}.bias"] for h in heads])
    return NumpyMLP([*body.weights, w], [*body.biases, b])


@njit(cache=True)
def hdao_decision(  # type: ignore[no-untyped-def]
    obs, x, goal, mean, inv, clip, buf, low, high, par, st, out
):
    """One HDAO decision in one compiled call (the scalar form of ``HDAOController``'s
    Python path): ``low``/``high`` = (weights, biases, buffers) of the two networks;
    ``par`` = [scale (3, m), lead (m), reached (m), macro_steps]; ``st`` (updated in place)
    = [target (3, NED m), mode, decisions since the high level acted, need (0/1)]."""
    n = mean.shape[0]
    normalise_into(obs, mean, inv, clip, buf)
    px, py, pz, psi = x[0], x[1], x[2], x[5]
    if st[5] == 0.0:
        dx, dy, dz = st[0] - px, st[1] - py, st[2] - pz
        if st[4] >= par[5] or math.sqrt(dx * dx + dy * dy + dz * dz) < par[4]:
            st[5] = 1.0
    if st[5] != 0.0:
        y = dense_chain(buf, high[0], high[1], high[2])  # reads buf[:n] only
        lx, ly, lz = goal[0] - px, goal[1] - py, goal[2] - pz
        d = math.sqrt(lx * lx + ly * ly + lz * lz)
        f = min(1.0, par[3] / max(d, 1e-9)) if par[3] > 0.0 else 0.0
        st[0] = px + f * lx + math.tanh(np.float64(y[0])) * par[0]
        st[1] = py + f * ly + math.tanh(np.float64(y[1])) * par[1]
        st[2] = pz + f * lz + math.tanh(np.float64(y[2])) * par[2]
        best = 3
        for j in range(4, y.shape[0]):  # argmax: the first of equal maxima
            if y[j] > y[best]:
                best = j
        st[3] = best - 3
        st[4] = 0.0
        st[5] = 0.0
    dx, dy, dz = st[0] - px, st[1] - py, st[2] - pz
    c, s = math.cos(psi), math.sin(psi)
    buf[n] = (c * dx + s * dy) / par[0]
    buf[n + 1] = (-s * dx + c * dy) / par[1]
    buf[n + 2] = dz / par[2]
    for j in range(buf.shape[0] - n - 3):
        buf[n + 3 + j] = 1.0 if j == int(st[3]) else 0.0
    st[4] += 1.0
    return clipped_action(dense_chain(buf, low[0], low[1], low[2]), out)


class PolicyController(Controller):
    """The deterministic (mean) action of a trained flat policy, from a safe checkpoint."""

    name: ClassVar[str] = "policy"
    needs_weights: ClassVar[bool] = True

    def __init__(self, weights: str | Path) -> None:
        tensors, side, meta, self.config, where = open_policy(weights, TrainConfig)
        # the observation it was trained on; never the world (auvctl.training.validate)
        self.env_overrides = policy_env(self.config.env, where)
        check_count(self.config.action_repeat, "meta.config.action_repeat", where, 1, 100)
        obs_dim = int(meta["obs_dim"])
        expected = policy_observation_size(self.env_overrides, where)
        if obs_dim != expected:
            raise CheckpointError(
                f"{where}: meta.obs_dim is {obs_dim} (expected {expected}, the observation of "
                "its environment settings)"
            )
        self.weights_sha256 = policy_identity(side)  # tensors + sidecar: in compare's hashes
        self.meta = meta
        check_rms(tensors, obs_dim, where)
        try:
            self._load(tensors, obs_dim, where)
        except CheckpointError:
            raise
        except (TypeError, ValueError) as exc:  # settings of the wrong type in the sidecar
            raise CheckpointError(f"{where}: meta.config has an unusable value ({exc})") from None
        self._k = 0
        self._a = np.zeros(3)

    def _load(self, tensors: dict[str, np.ndarray], obs_dim: int, where: str) -> None:
        hidden = as_list(self.config.actor_hidden, "meta.config.actor_hidden", where)
        check_layers(tensors, "actor.body.", obs_dim, hidden, where)
        check_mlp(tensors, ["actor.mean"], (hidden[-1], 3), where)
        # body layers, ReLU, then the mean head: one MLP, one call per decision
        self.net = _head_mlp(tensors, "actor.", ["actor.mean"])
        self.norm = ObservationNormaliser(tensors["rms.mean"], tensors["rms.var"])

    def reset(self, seed: int, world: dict[str, Any]) -> None:
        self._k = 0

    def decide(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """One decision (no action hold), clipped to [-1, 1]."""
        if self.net._kernel:
            n, net = self.norm, self.net
            return policy_decision(
                obs, n.mean, n.inv, n.clip32, n.buf, net._wt_t, net._b_t, net._buf_t, np.empty(3)
            )
        a = self.net(self.norm(obs)).astype(np.float64)
        np.maximum(a, -1.0, out=a)
        np.minimum(a, 1.0, out=a)
        return a

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if self._k % self.config.action_repeat == 0:
            self._a = self.decide(obs, info)
        self._k += 1
        return self._a


class HDAOController(PolicyController):
    """HDAO's two levels: every ``macro_steps`` decisions (or when the subgoal is reached)
    the high level sets a subgoal target (NED, m) and a mode; every decision the low
    level acts on the observation, the remaining subgoal and the mode.  ``info`` must hold
    ``auv_state`` (the harness passes it)."""

    name: ClassVar[str] = "hdao"

    def _load(self, tensors: dict[str, np.ndarray], obs_dim: int, where: str) -> None:
        cfg = self.config
        if not cfg.hierarchical or "actor_h.gauss.mean.weight" not in tensors:
            raise CheckpointError(f"{where}: not a hierarchical (HDAO) policy")
        n_ctx = 3 + len(MODES)
        low = as_list(cfg.actor_hidden, "meta.config.actor_hidden", where)
        high = as_list(cfg.high_actor_hidden, "meta.config.high_actor_hidden", where)
        check_layers(tensors, "actor.body.", obs_dim + n_ctx, low, where)
        check_mlp(tensors, ["actor.mean"], (low[-1], 3), where)
        check_layers(tensors, "actor_h.gauss.body.", obs_dim, high, where)
        check_mlp(tensors, ["actor_h.gauss.mean"], (high[-1], 3), where)
        check_mlp(tensors, ["actor_h.mode"], (high[-1], len(MODES)), where)
        check_count(cfg.macro_steps, "meta.config.macro_steps", where, 1, 1000)
        scale = cfg.subgoal_scale
        if len(scale) != 3 or not all(math.isfinite(v) and v > 0 for v in scale):
            raise CheckpointError(f"{where}: meta.config.subgoal_scale is {scale!r} (expected "
                                  "3 positive numbers, m)")  # fmt: skip
        self.low = _head_mlp(tensors, "actor.", ["actor.mean"])
        self.high = _head_mlp(tensors, "actor_h.gauss.", ["actor_h.gauss.mean", "actor_h.mode"])
        self.norm = ObservationNormaliser(tensors["rms.mean"], tensors["rms.var"], extra=n_ctx)
        self.scale = tuple(float(v) for v in cfg.subgoal_scale)
        self.obs_dim = obs_dim
        self.target: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.mode = 0
        self._macro = 0
        self._need = True
        self._onehot = np.eye(len(MODES), dtype=np.float32)
        cfg_par = [*self.scale, cfg.subgoal_lead, cfg.subgoal_reached, cfg.macro_steps]
        self._par = np.array(cfg_par, dtype=np.float64)
        self._nets = tuple((m._wt_t, m._b_t, m._buf_t) for m in (self.low, self.high))

    def _decide_compiled(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        st = np.array([*self.target, self.mode, self._macro, float(self._need)])
        n = self.norm
        a = hdao_decision(
            obs, info["auv_state"], info["goal"], n.mean, n.inv, n.clip32, n.buf,
            self._nets[0], self._nets[1], self._par, st, np.empty(3),
        )  # fmt: skip
        self.target = (float(st[0]), float(st[1]), float(st[2]))
        self.mode, self._macro, self._need = int(st[3]), int(st[4]), bool(st[5])
        return a

    def reset(self, seed: int, world: dict[str, Any]) -> None:
        super().reset(seed, world)
        self._macro = 0
        self._need = True

    def decide(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if self.low._kernel and self.high._kernel:
            return self._decide_compiled(obs, info)
        x = info["auv_state"]
        px, py, pz, psi = float(x[0]), float(x[1]), float(x[2]), float(x[5])
        buf = self.norm(obs)
        n = self.obs_dim
        t = self.target
        if not self._need and (
            self._macro >= self.config.macro_steps
            or math.dist((t[0], t[1], t[2]), (px, py, pz)) < self.config.subgoal_reached
        ):
            self._need = True
        if self._need:
            out = self.high(buf[:n])
            # hierarchy.subgoal_target for one sample, in scalars (numpy's per-call cost
            # on 3-vectors is larger than the arithmetic)
            goal = info["goal"]
            lx, ly, lz = float(goal[0]) - px, float(goal[1]) - py, float(goal[2]) - pz
            lead = self.config.subgoal_lead
            d = math.sqrt(lx * lx + ly * ly + lz * lz)
            f = min(1.0, lead / max(d, 1e-9)) if lead > 0.0 else 0.0
            sc = self.scale
            self.target = t = (
                px + f * lx + math.tanh(float(out[0])) * sc[0],
                py + f * ly + math.tanh(float(out[1])) * sc[1],
                pz + f * lz + math.tanh(float(out[2])) * sc[2],
            )
            self.mode = int(np.argmax(out[3:]))
            self._macro = 0
            self._need = False
        # remaining subgoal in the yaw frame (hierarchy.subgoal_context, one sample)
        dx, dy, dz = t[0] - px, t[1] - py, t[2] - pz
        c, s = math.cos(psi), math.sin(psi)
        sc = self.scale
        buf[n] = (c * dx + s * dy) / sc[0]
        buf[n + 1] = (-s * dx + c * dy) / sc[1]
        buf[n + 2] = dz / sc[2]
        buf[n + 3 :] = self._onehot[self.mode]
        self._macro += 1
        a = self.low(buf).astype(np.float64)
        np.maximum(a, -1.0, out=a)
        np.minimum(a, 1.0, out=a)
        return a
