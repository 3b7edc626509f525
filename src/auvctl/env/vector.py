"""Batched environments: a gymnasium VectorEnv and a stable-baselines3 VecEnv.

Both wrap one :class:`~auvctl.env.engine.AUVAvoidCore` of N slots and reset finished
episodes in the same step (gymnasium's ``SAME_STEP`` autoreset; SB3's convention), with the
final observation in the infos.  Slot i seeded with ``seed + i`` plays exactly the episodes
that :class:`~auvctl.env.gym_env.AUVAvoidEnv` plays after ``reset(seed=seed + i)``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auvctl.env.config import EnvConfig, make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.env.gym_env import ACTION_SPACE, MAX_SEED, observation_space
from auvctl.env.layout import OUTCOMES, REWARD_TERMS

_OUTCOME_NAMES = np.array(OUTCOMES, dtype=object)


class _Batch:
    """Seeding, stepping and autoreset shared by the two wrappers."""

    def __init__(self, config: EnvConfig, n: int) -> None:
        if n < 1:
            raise ValueError("num_envs must be >= 1")
        self.config = config
        self.n = n
        self.core = AUVAvoidCore(config, n=n)
        self.seeds: list[np.random.Generator | None] = [None] * n

    def reset(self, seed: int | Sequence[int] | None) -> None:
        if seed is None:
            seeds: list[int | None] = [None] * self.n
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.n)]
        else:
            seeds = [None if s is None else int(s) for s in seed]
            if len(seeds) != self.n:
                raise ValueError(f"need {self.n} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            self._reset_slot(i, s)
        self.core.refresh()

    def _reset_slot(self, i: int, seed: int | None) -> None:
        if seed is not None:
            if not 0 <= seed <= MAX_SEED:
                raise ValueError(f"seed must be in [0, 2**63), got {seed}")
            self.seeds[i] = np.random.default_rng(seed)
            episode = seed
        else:
            if self.seeds[i] is None:
                self.seeds[i] = np.random.default_rng()
            episode = int(self.seeds[i].integers(0, MAX_SEED))  # type: ignore[union-attr]
        self.core.reset_env(i, episode)

    def step(
        self, actions: np.ndarray
    ) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, dict[str, Any] | None
    ]:
        reward, term, trunc = self.core.step(np.asarray(actions, dtype=np.float64))
        reward, term, trunc = reward.copy(), term.copy(), trunc.copy()
        done = term | trunc
        final_obs = final_info = None
        if done.any():
            final_obs = self.core.observe()
            final_info = self.infos()
            for i in np.flatnonzero(done):
                self._reset_slot(int(i), None)
            self.core.refresh()
        return self.core.observe(), reward, term, trunc, final_obs, final_info

    def step_next(
        self, actions: np.ndarray, pending: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """gymnasium's NEXT_STEP autoreset: slots that ended at the previous step
        (``pending``) are reset now, their actions ignored (reward 0, not done)."""
        reward, term, trunc = self.core.step(np.asarray(actions, dtype=np.float64))
        reward, term, trunc = reward.copy(), term.copy(), trunc.copy()
        if pending.any():
            for i in np.flatnonzero(pending):
                self._reset_slot(int(i), None)
            self.core.refresh()
            reward[pending], term[pending], trunc[pending] = 0.0, False, False
        return self.core.observe(), reward, term, trunc

    def infos(self) -> dict[str, Any]:
        """The single environment's info, batched (the same keys and nesting as
        gymnasium's sync and async vector modes give: arrays with a leading slot axis).
        ``origin`` is (N, 2) lat, lon in deg, NaN where no current file is used (gymnasium's
        sync and async modes stack the single env's ``None`` or tuple instead);
        ``truth.current_model`` (a per-slot description) is left out."""
        c, ob, pc = self.core, self.core.obstacles, self.core.perception
        truth = {"pos": ob.pos.copy(), "vel": ob.vel.copy(), "radius": ob.radius.copy(),
                 "active": ob.active.copy()}  # fmt: skip
        # the obstacles the vehicles perceive (sonar tracks, or the truth)
        told = truth if not pc.active else {
            "pos": pc.pos.copy(), "vel": pc.vel.copy(), "radius": pc.radius.copy(),
            "active": pc.seen.copy()}  # fmt: skip
        # a current file's per-slot origin (lat, lon deg), else NaN
        origin = getattr(c.current, "origin", None)
        origin = np.full((c.n, 2), np.nan) if origin is None else np.array(origin, np.float64)
        return {
            "outcome": _OUTCOME_NAMES[c.outcome],
            "reward_terms": {k: c._terms[:, j].copy() for j, k in enumerate(REWARD_TERMS)},
            "t": c.t.copy(),
            "episode_seed": c.episode_seed.copy(),
            "auv_state": c.sim.x.copy(),
            "applied_input": c.actuators.reported(c.sim.u).copy(),
            "goal": c.goal.copy(),
            "start": c.start.copy(),
            "obstacles": told,
            "current": c.vc_known.copy(),
            "current_valid": c.vc_valid.copy(),
            "origin": origin,
            "min_clearance": c._told("min_clear", c.min_clearance).copy(),
            "risk_max": c._told("risk_max", c.risk_max).copy(),
            "cti_max": c._told("cti_max", c.cti_max).copy(),
            "goal_distance": c.goal_dist.copy(),
            "cost": (c.min_clearance < c.config.reward.cost_margin).astype(np.float64),
            "truth": {
                "current": c.vc.copy(),
                "applied_input": c.sim.u.copy(),
                "obstacles": truth,
                "min_clearance": c.min_clearance.copy(),
                "cti_max": c.cti_max.copy(),
            },
        }


class AUVAvoidVectorEnv(VectorEnv):
    """N environments stepped in one call (gymnasium VectorEnv).

    ``autoreset_mode``: ``"next_step"`` (default, gymnasium's own default: a finished slot
    returns its final observation, and the next ``step`` resets it, ignoring its action)
    or ``"same_step"`` (the reset happens in the same step; the final observation and info
    are in ``final_obs`` / ``final_info`` with the masks ``_final_obs`` / ``_final_info``).
    ``infos`` hold arrays over the N slots (outcome names, reward terms, AUV states, goals,
    obstacle positions/velocities/radii, currents).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 8,
        config: EnvConfig | None = None,
        autoreset_mode: str | AutoresetMode = "next_step",
        **kwargs: Any,
    ) -> None:
        modes = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
        mode = modes.get(str(autoreset_mode).lower(), autoreset_mode)
        if mode not in modes.values():
            raise ValueError(f"autoreset_mode {autoreset_mode!r}: use next_step or same_step")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.config = config if config is not None else make_config(**kwargs)
        self._batch = _Batch(self.config, num_envs)
        self.num_envs = num_envs
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = ACTION_SPACE
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._pending = np.zeros(num_envs, dtype=bool)

    @property
    def core(self) -> AUVAvoidCore:
        return self._batch.core

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._batch.reset(seed)
        self._pending[:] = False
        return self.core.observe(), self._batch.infos()

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP:
            obs, rew, term, trunc = self._batch.step_next(actions, self._pending)
            self._pending = term | trunc
            return obs, rew, term, trunc, self._batch.infos()
        obs, rew, term, trunc, final_obs, final_info = self._batch.step(actions)
        infos = self._batch.infos()
        if final_obs is not None and final_info is not None:
            done = term | trunc
            fo = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                fo[i] = final_obs[i]
            infos["final_obs"], infos["_final_obs"] = fo, done
            infos["final_info"], infos["_final_info"] = final_info, done
        return obs, rew, term, trunc, infos


def make_sb3_vec_env(
    num_envs: int = 8, config: EnvConfig | None = None, seed: int | None = None, **kwargs: Any
):  # type: ignore[no-untyped-def]
    """A stable-baselines3 ``VecEnv`` over the same batched core (imports SB3 lazily).

    A finished episode's info holds SB3's ``terminal_observation`` and
    ``TimeLimit.truncated``, the ``outcome``, and ``episode`` statistics as SB3's
    ``Monitor`` writes them (``r`` return, ``l`` length in steps, ``t`` wall seconds since
    the env was made), so SB3 logs ``ep_rew_mean`` without a ``VecMonitor``."""
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class AUVAvoidSB3VecEnv(VecEnv):
        """SB3 VecEnv: per-env info dicts with ``terminal_observation`` and
        ``TimeLimit.truncated``, as SB3's algorithms expect."""

        def __init__(self) -> None:
            cfg = config if config is not None else make_config(**kwargs)
            self._batch = _Batch(cfg, num_envs)
            self.config = cfg
            self.render_mode = None
            super().__init__(num_envs, observation_space(cfg), ACTION_SPACE)
            self._actions = np.zeros((num_envs, 3))
            self._seed = seed
            self._ret, self._len = np.zeros(num_envs), np.zeros(num_envs, dtype=np.int64)
            self._t0 = time.time()

        def reset(self):  # type: ignore[no-untyped-def]
            self._ret[:], self._len[:] = 0.0, 0
            self._batch.reset(self._seed)
            self._seed = None  # later resets continue each slot's seed stream
            return self._batch.core.observe()

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions, dtype=np.float64).reshape(num_envs, 3)

        def step_wait(self):  # type: ignore[no-untyped-def]
            obs, rew, term, trunc, final_obs, final_info = self._batch.step(self._actions)
            outcomes = final_info["outcome"] if final_info is not None else None
            infos: list[dict[str, Any]] = [{} for _ in range(num_envs)]
            self._ret += rew
            self._len += 1
            if final_obs is not None and outcomes is not None:
                for i in np.flatnonzero(term | trunc):
                    infos[i] = {
                        "terminal_observation": final_obs[i],
                        "outcome": outcomes[i],
                        "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                        "episode": {"r": float(self._ret[i]), "l": int(self._len[i]),
                                    "t": round(time.time() - self._t0, 6)},
                    }  # fmt: skip
                    self._ret[i], self._len[i] = 0.0, 0
            return obs, rew.astype(np.float32), term | trunc, infos

        def seed(self, seed: int | None = None):  # type: ignore[no-untyped-def]
            self._seed = seed
            return [None if seed is None else seed + i for i in range(num_envs)]

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):  # type: ignore[no-untyped-def]
            return [getattr(self, attr_name) for _ in self._idx(indices)]

        def set_attr(self, attr_name, value, indices=None) -> None:  # type: ignore[no-untyped-def]
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kw):  # type: ignore[no-untyped-def]
            return [getattr(self, method_name)(*args, **kw) for _ in self._idx(indices)]

        def env_is_wrapped(self, wrapper_class, indices=None):  # type: ignore[no-untyped-def]
            return [False for _ in self._idx(indices)]

        def _idx(self, indices):  # type: ignore[no-untyped-def]
            if indices is None:
                return range(num_envs)
            return [indices] if isinstance(indices, int) else indices

    return AUVAvoidSB3VecEnv()


__all__ = ["AUVAvoidVectorEnv", "make_sb3_vec_env"]
