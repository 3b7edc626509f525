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
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auvctl.env.config import EnvConfig, make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.env.gym_env import ACTION_SPACE, MAX_SEED, _generator, observation_space
from auvctl.env.layout import OUTCOMES, REWARD_TERMS

_OUTCOME_NAMES = np.array(OUTCOMES, dtype=object)


def _stack(values: list[Any]) -> Any:
    """Per-slot values stacked as gymnasium's ``VectorEnv._add_info`` stacks them."""
    v = values[0]
    if isinstance(v, dict):
        return {k: _stack([d[k] for d in values]) for k in v}
    if type(v) in (int, float, bool) or isinstance(v, np.number):
        return np.array(values, dtype=type(v))
    if isinstance(v, np.ndarray):
        return np.stack(values)
    out = np.full(len(values), None, dtype=object)
    for i, x in enumerate(values):
        out[i] = x
    return out


def with_masks(infos: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """``infos`` with gymnasium's ``_key`` mask (a copy of ``mask``, (N,) bool: which slots
    hold the entry) beside every key, at every level of nesting."""
    out: dict[str, Any] = {}
    for k, v in infos.items():
        out[k] = with_masks(v, mask) if isinstance(v, dict) else v
        out[f"_{k}"] = mask.copy()
    return out


class _Batch:
    """Seeding, stepping and autoreset shared by the two wrappers."""

    def __init__(self, config: EnvConfig, n: int, trails: bool = False) -> None:
        if n < 1:
            raise ValueError("num_envs must be >= 1")
        self.config = config
        self.n = n
        self.core = AUVAvoidCore(config, n=n)
        self.seeds: list[np.random.Generator | None] = [None] * n
        self._models: list[dict[str, Any] | None] = [None] * n  # describe(i), per episode
        #: each slot's positions this episode (NED m), for rendering; None: not kept
        self.trails: list[list[np.ndarray]] | None = [[] for _ in range(n)] if trails else None
        self._renderer: Any = None
        self.outcome = np.zeros(n, dtype=np.int64)  # the last step's, before any autoreset
        self.cost = np.zeros(n)

    def reset(self, seed: int | Sequence[int] | None, mask: np.ndarray | None = None) -> None:
        """Reset every slot, or those of ``mask`` ((N,) bool), with gymnasium's seeds."""
        if seed is None:
            seeds: list[int | None] = [None] * self.n
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.n)]
        else:
            seeds = [None if s is None else int(s) for s in seed]
            if len(seeds) != self.n:
                raise ValueError(f"need {self.n} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            if mask is None or mask[i]:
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
        self._models[i] = None
        if self.trails is not None:
            self.trails[i] = [self.core.sim.x[i, :3].copy()]

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One core step; keeps each slot's outcome and cost before any autoreset."""
        reward, term, trunc = self.core.step(np.asarray(actions, dtype=np.float64))
        c = self.core
        np.copyto(self.outcome, c.outcome)
        np.copyto(self.cost, c.min_clearance < c.config.reward.cost_margin)
        if self.trails is not None:
            for i in range(self.n):
                self.trails[i].append(c.sim.x[i, :3].copy())
        return reward.copy(), term.copy(), trunc.copy()

    def step(
        self, actions: np.ndarray
    ) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, dict[str, Any] | None
    ]:
        reward, term, trunc = self._advance(actions)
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
        reward, term, trunc = self._advance(actions)
        if pending.any():
            for i in np.flatnonzero(pending):
                self._reset_slot(int(i), None)
            self.core.refresh()
            reward[pending], term[pending], trunc[pending] = 0.0, False, False
        return self.core.observe(), reward, term, trunc

    def current_models(self) -> dict[str, Any]:
        """``truth.current_model`` of every slot, stacked (described once per episode)."""
        for i, m in enumerate(self._models):
            if m is None:
                self._models[i] = self.core.current.describe(i)
        return _stack(self._models)

    def infos(self) -> dict[str, Any]:
        """The single environment's info, batched: the same keys and nesting as
        gymnasium's sync and async vector modes give (arrays with a leading slot axis),
        without the ``_key`` masks (:func:`with_masks` adds them)."""
        c, ob, pc = self.core, self.core.obstacles, self.core.perception
        truth = {"pos": ob.pos.copy(), "vel": ob.vel.copy(), "radius": ob.radius.copy(),
                 "active": ob.active.copy()}  # fmt: skip
        # the obstacles the vehicles perceive (sonar tracks, or the truth)
        told = truth if not pc.active else {
            "pos": pc.pos.copy(), "vel": pc.vel.copy(), "radius": pc.radius.copy(),
            "active": pc.seen.copy()}  # fmt: skip
        # a current file's per-slot origin (lat, lon deg), else (0, 0) and not valid
        origin = getattr(c.current, "origin", None)
        valid = np.full(c.n, origin is not None)
        origin = np.zeros((c.n, 2)) if origin is None else np.array(origin, np.float64)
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
            "origin_valid": valid,
            "min_clearance": c._told("min_clear", c.min_clearance).copy(),
            "risk_max": c._told("risk_max", c.risk_max).copy(),
            "cti_max": c._told("cti_max", c.cti_max).copy(),
            "goal_distance": c.goal_dist.copy(),
            "cost": (c.min_clearance < c.config.reward.cost_margin).astype(np.float64),
            "truth": {
                "current": c.vc.copy(),
                "applied_input": c.sim.u.copy(),
                "obstacles": truth,
                "current_model": self.current_models(),
                "min_clearance": c.min_clearance.copy(),
                "cti_max": c.cti_max.copy(),
            },
        }

    def frames(self) -> tuple[np.ndarray, ...]:
        """Every slot's frame (H, W, 3) uint8 (:class:`auvctl.env.render.FrameRenderer`:
        one figure for all, not pickled)."""
        from auvctl.env.render import FrameRenderer

        assert self.trails is not None
        if self._renderer is None:
            self._renderer = FrameRenderer(self.core)
        r = self._renderer
        return tuple(
            r.frame(self.core, i, np.array(t).reshape(-1, 3)) for i, t in enumerate(self.trails)
        )

    def __getstate__(self) -> dict[str, Any]:
        """Saved: configuration, size, seed streams, trails, last outcomes and costs, the
        step limit and the core's snapshot (compiled parts are rebuilt on load)."""
        return {
            "config": self.config,
            "n": self.n,
            "seeds": [None if g is None else g.bit_generator.state for g in self.seeds],
            "trails": None if self.trails is None else [[p.copy() for p in t] for t in self.trails],
            "outcome": self.outcome.copy(),
            "cost": self.cost.copy(),
            "step_limit": self.core.step_limit,
            "core": self.core.snapshot(),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["config"], state["n"], state["trails"] is not None)  # type: ignore[misc]
        self.seeds = [_generator(g) for g in state["seeds"]]
        self.trails = state["trails"]
        self.outcome, self.cost = state["outcome"].copy(), state["cost"].copy()
        self.core.set_step_limit(state["step_limit"])
        self.core.restore(state["core"])


_MODES = {
    "next_step": AutoresetMode.NEXT_STEP,
    "same_step": AutoresetMode.SAME_STEP,
    "disabled": AutoresetMode.DISABLED,
}


def autoreset_mode_of(value: str | AutoresetMode) -> AutoresetMode:
    """gymnasium's AutoresetMode from itself or its name (``next_step``, ``same_step``,
    ``disabled``, any case)."""
    if isinstance(value, AutoresetMode):
        return value
    mode = _MODES.get(str(value).lower())
    if mode is None:
        raise ValueError(f"autoreset_mode {value!r}: use next_step, same_step or disabled")
    return mode


class AUVAvoidVectorEnv(VectorEnv):
    """N environments stepped in one call (gymnasium VectorEnv).

    ``autoreset_mode``: ``"next_step"`` (default, gymnasium's own default: a finished slot
    returns its final observation, and the next ``step`` resets it, ignoring its action),
    ``"same_step"`` (the reset happens in the same step; the final observation and info
    are in ``final_obs`` / ``final_info`` with the masks ``_final_obs`` / ``_final_info``)
    or ``"disabled"`` (the caller resets finished slots with
    ``reset(options={"reset_mask": mask})``; stepping one first raises ``ResetNeeded``).
    ``infos`` hold arrays over the N slots with gymnasium's ``_key`` masks, the keys of
    the sync and async modes.  ``render_mode="rgb_array"``: ``render()`` returns every
    slot's frame.  ``max_episode_steps``: episodes end after that many steps as
    ``timeout``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
    }

    def __init__(
        self,
        num_envs: int = 8,
        config: EnvConfig | None = None,
        autoreset_mode: str | AutoresetMode = "next_step",
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        **kwargs: Any,
    ) -> None:
        mode = autoreset_mode_of(autoreset_mode)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: choose None or rgb_array")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.config = config if config is not None else make_config(**kwargs)
        self._batch = _Batch(self.config, num_envs, trails=render_mode is not None)
        self._batch.core.set_step_limit(max_episode_steps)
        self._spaces(num_envs)
        self._pending = np.zeros(num_envs, dtype=bool)

    def _spaces(self, num_envs: int) -> None:
        self.num_envs = num_envs
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = ACTION_SPACE
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    @property
    def core(self) -> AUVAvoidCore:
        return self._batch.core

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be ({self.num_envs},) bool "
                                 "with at least one True")  # fmt: skip
        self._batch.reset(seed, mask)
        every = np.ones(self.num_envs, dtype=bool)
        self._pending[every if mask is None else mask] = False
        return self.core.observe(), with_masks(self._batch.infos(), every if mask is None else mask)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        mode = self.metadata["autoreset_mode"]
        every = np.ones(self.num_envs, dtype=bool)
        if mode == AutoresetMode.NEXT_STEP:
            obs, rew, term, trunc = self._batch.step_next(actions, self._pending)
            self._pending = term | trunc
            return obs, rew, term, trunc, with_masks(self._batch.infos(), every)
        if mode == AutoresetMode.DISABLED:
            if self._pending.any():
                raise ResetNeeded(
                    f"slots {np.flatnonzero(self._pending).tolist()} have ended: reset them "
                    "with reset(options={'reset_mask': mask}) (autoreset_mode disabled)"
                )
            obs, rew, term, trunc = self._batch.step_next(actions, self._pending)
            self._pending = term | trunc
            return obs, rew, term, trunc, with_masks(self._batch.infos(), every)
        obs, rew, term, trunc, final_obs, final_info = self._batch.step(actions)
        infos = with_masks(self._batch.infos(), every)
        if final_obs is not None and final_info is not None:
            done = term | trunc
            fo = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                fo[i] = final_obs[i]
            infos["final_obs"], infos["_final_obs"] = fo, done
            infos["final_info"], infos["_final_info"] = with_masks(final_info, done), done
        return obs, rew, term, trunc, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """With ``render_mode="rgb_array"``: every slot's frame (H, W, 3) uint8; else None."""
        return self._batch.frames() if self.render_mode == "rgb_array" else None

    def __getstate__(self) -> dict[str, Any]:
        """Saved: autoreset mode, render mode, spec, the slots waiting for a reset and the
        batch (:meth:`_Batch.__getstate__`)."""
        return {
            "autoreset_mode": self.metadata["autoreset_mode"],
            "render_mode": self.render_mode,
            "spec": getattr(self, "spec", None),
            "pending": self._pending.copy(),
            "batch": self._batch,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        batch = state["batch"]
        self.metadata = {**type(self).metadata, "autoreset_mode": state["autoreset_mode"]}
        self.render_mode = state["render_mode"]
        self.config = batch.config
        self._batch = batch
        self._spaces(batch.n)
        self.spec = state["spec"]
        self._pending = state["pending"].copy()


def make_sb3_vec_env(
    num_envs: int = 8, config: EnvConfig | None = None, seed: int | None = None, **kwargs: Any
):  # type: ignore[no-untyped-def]
    """A stable-baselines3 ``VecEnv`` over the same batched core (imports SB3 lazily).

    Every step's info holds the ``outcome`` and the safe-RL ``cost`` (of the step that
    ended, before any reset); a finished episode's info adds SB3's
    ``terminal_observation`` and ``TimeLimit.truncated``, and ``episode`` statistics as
    SB3's ``Monitor`` writes them (``r`` return, ``l`` length in steps, ``t`` wall seconds
    since the env was made), so SB3 logs ``ep_rew_mean`` without a ``VecMonitor`` and
    ``env_is_wrapped(Monitor)`` is True (``evaluate_policy`` reads them)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class AUVAvoidSB3VecEnv(VecEnv):
        """SB3 VecEnv: per-env info dicts with ``outcome`` and ``cost``, and
        ``terminal_observation`` and ``TimeLimit.truncated`` as SB3's algorithms expect."""

        def __init__(self) -> None:
            import gymnasium as gym

            cfg = config if config is not None else make_config(**kwargs)
            self._batch = _Batch(cfg, num_envs)
            self.config = cfg
            self.render_mode = None
            self.spec = gym.spec("auvctl/AUVAvoid-v0")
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
            obs, rew, term, trunc, final_obs, _ = self._batch.step(self._actions)
            b = self._batch
            infos: list[dict[str, Any]] = [
                {"outcome": o, "cost": float(c)}
                for o, c in zip(_OUTCOME_NAMES[b.outcome], b.cost, strict=True)
            ]
            self._ret += rew
            self._len += 1
            if final_obs is not None:
                for i in np.flatnonzero(term | trunc):
                    infos[i].update({
                        "terminal_observation": final_obs[i],
                        "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                        "episode": {"r": float(self._ret[i]), "l": int(self._len[i]),
                                    "t": round(time.time() - self._t0, 6)},
                    })  # fmt: skip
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
            # the episode statistics are Monitor's: it reads as Monitor-wrapped
            return [issubclass(Monitor, wrapper_class) for _ in self._idx(indices)]

        def _idx(self, indices):  # type: ignore[no-untyped-def]
            if indices is None:
                return range(num_envs)
            return [indices] if isinstance(indices, int) else indices

    return AUVAvoidSB3VecEnv()


__all__ = ["AUVAvoidVectorEnv", "make_sb3_vec_env"]
