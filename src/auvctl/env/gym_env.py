"""``auvctl/AUVAvoid-v0``: the single gymnasium environment (a batch of one)."""

from __future__ import annotations

import sys
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from auvctl.env.config import EnvConfig, make_config
from auvctl.env.engine import AUVAvoidCore

MAX_SEED = 2**63 - 1


def observation_space(config: EnvConfig) -> gym.spaces.Box:
    """The (normalised, clipped) observation space of one environment."""
    from auvctl.env.layout import observation_size

    c = config.observation.clip
    d = observation_size(config.observation.k_nearest)
    return gym.spaces.Box(-c, c, (d,), dtype=np.float32)


ACTION_SPACE = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)


def _limit_of_gym_make() -> int | None:
    """The step limit ``gymnasium.make`` is building this env with (its
    ``max_episode_steps``, else the spec's), or None outside ``make``.

    ``make`` wraps the env in a ``TimeLimit`` without telling the env; reading the limit
    from ``make``'s arguments lets the env end the episode itself, as ``timeout`` in the
    info and with the observation's elapsed-time entry counting against it."""
    frame = sys._getframe(1)
    for _ in range(4):  # AUVAvoidEnv.__init__ <- (a subclass's __init__) <- make
        frame = frame.f_back  # type: ignore[assignment]
        if frame is None:
            return None
        if frame.f_code.co_name == "make" and frame.f_globals.get("__name__", "").startswith(
            "gymnasium.envs"
        ):
            limit = frame.f_locals.get("max_episode_steps")
            if limit is None:
                limit = getattr(frame.f_locals.get("env_spec"), "max_episode_steps", None)
            return None if limit is None or int(limit) < 1 else int(limit)
    return None


def _generator(state: dict[str, Any] | None) -> np.random.Generator | None:
    """A numpy Generator in the bit-generator ``state`` saved by pickling (None: None)."""
    if state is None:
        return None
    bits = getattr(np.random, state["bit_generator"])()
    bits.state = state
    return np.random.Generator(bits)


class AUVAvoidEnv(gym.Env):
    """3D obstacle avoidance for the REMUS 100 in ocean currents (paper Sec. 2.4).

    Keyword arguments: ``scenario`` (``static``, ``low-speed``, ``high-speed`` or a
    :class:`~auvctl.world.Scenario`), ``risk`` (``cti``, ``dcpa``, ``tcpa``, ``distance``),
    ``current`` (a current name or :class:`~auvctl.world.CurrentSpec`), ``reward`` and
    ``observation`` (dicts or config objects), or a whole ``config``; further keywords
    override scenario fields.  Action: Box[-1, 1]^3 -> thrust, rudder, stern plane.
    ``reset(seed=s)`` plays episode ``s`` of the scenario; later resets without a seed draw
    episode seeds from a generator seeded with ``s``.  Made with
    ``gym.make(..., max_episode_steps=N)``, episodes end after N steps as ``timeout``
    (truncated), and the observation's elapsed-time entry counts against N.  Pickling
    and ``copy.deepcopy`` save the state listed in :meth:`__getstate__` and rebuild the
    compiled parts: the copy continues the same episode bit for bit.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self, config: EnvConfig | None = None, render_mode: str | None = None, **kwargs: Any
    ) -> None:
        super().__init__()
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode {render_mode!r}: choose None or "
                + ", ".join(self.metadata["render_modes"])
            )
        self.render_mode = render_mode
        self.config = config if config is not None else make_config(**kwargs)
        self.core = AUVAvoidCore(self.config, n=1)
        self.observation_space = observation_space(self.config)
        self.action_space = ACTION_SPACE
        self._seeds: np.random.Generator | None = None
        self._action = np.zeros((1, 3))
        self._ended = True  # step() needs a reset() first
        self._trail: list[np.ndarray] = []  # the vehicle's positions, for render()
        self._make_limit = _limit_of_gym_make()  # gym.make's max_episode_steps, else None
        self._renderer: Any = None  # auvctl.env.render.FrameRenderer, made by render()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None and (
            isinstance(seed, bool)
            or not isinstance(seed, int | np.integer)
            or not 0 <= int(seed) <= MAX_SEED
        ):  # checked before gymnasium's own check, which raises its own error type
            raise ValueError(f"seed must be an integer in [0, 2**63), got {seed!r}")
        super().reset(seed=seed)
        if seed is not None:
            if not 0 <= int(seed) <= MAX_SEED:
                raise ValueError(f"seed must be in [0, 2**63), got {seed}")
            self._seeds = np.random.default_rng(int(seed))
            episode = int(seed)
        else:
            if self._seeds is None:
                self._seeds = np.random.default_rng()
            episode = int(self._seeds.integers(0, MAX_SEED))
        self.core.set_step_limit(self._make_limit)
        self.core.reset_env(0, episode)
        self.core.refresh()
        self._ended = False
        self._trail = [self.core.sim.x[0, :3].copy()] if self.render_mode else []
        return self.core.observe()[0], self.core.info(0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._ended:
            raise ResetNeeded("the episode has ended (or never started): call reset() first")
        a = np.asarray(action)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"action must be numbers, got an array of dtype {a.dtype}")
        if a.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {a.shape}")
        self._action[0] = a
        reward, terminated, truncated = self.core.step(self._action)
        self._ended = bool(terminated[0] or truncated[0])
        if self.render_mode:
            self._trail.append(self.core.sim.x[0, :3].copy())
        return (
            self.core.observe()[0],
            float(reward[0]),
            bool(terminated[0]),
            bool(truncated[0]),
            self.core.info(0),
        )

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: the current frame (H, W, 3) uint8, top and side
        views (:mod:`auvctl.env.render`); else None."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:  # one figure for every frame (not pickled: rebuilt)
            from auvctl.env.render import FrameRenderer

            self._renderer = FrameRenderer(self.core)
        return self._renderer.frame(self.core, 0, np.array(self._trail).reshape(-1, 3))

    def __getstate__(self) -> dict[str, Any]:
        """The saved state, listed: configuration, render mode, spec, the seed streams
        (bit-generator states), the held action, whether the episode ended, the render
        trail and the core's :meth:`~auvctl.env.engine.AUVAvoidCore.snapshot`."""
        return {
            "config": self.config,
            "render_mode": self.render_mode,
            "spec": getattr(self, "spec", None),
            "seeds": None if self._seeds is None else self._seeds.bit_generator.state,
            "np_random": None if self._np_random is None else self._np_random.bit_generator.state,
            "np_random_seed": getattr(self, "_np_random_seed", None),
            "action": self._action.copy(),
            "ended": self._ended,
            "trail": [p.copy() for p in self._trail],
            "make_limit": self._make_limit,
            "step_limit": self.core.step_limit,
            "core": self.core.snapshot(),
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild the env from its configuration (compiled parts anew), then restore."""
        self.__init__(config=state["config"], render_mode=state["render_mode"])  # type: ignore[misc]
        self.spec = state["spec"]
        self._seeds = _generator(state["seeds"])
        self._np_random = _generator(state["np_random"])
        self._np_random_seed = state["np_random_seed"]
        self._action = state["action"].copy()
        self._ended = state["ended"]
        self._trail = [p.copy() for p in state["trail"]]
        self._make_limit = state["make_limit"]
        self.core.set_step_limit(state["step_limit"])
        self.core.restore(state["core"])

    @property
    def episode_seed(self) -> int:
        """Seed of the episode being played."""
        return int(self.core.episode_seed[0])
