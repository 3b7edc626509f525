"""``auvctl/AUVAvoid-v0``: the single gymnasium environment (a batch of one)."""

from __future__ import annotations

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


class AUVAvoidEnv(gym.Env):
    """3D obstacle avoidance for the REMUS 100 in ocean currents (paper Sec. 2.4).

    Keyword arguments: ``scenario`` (``static``, ``low-speed``, ``high-speed`` or a
    :class:`~auvctl.world.Scenario`), ``risk`` (``cti``, ``dcpa``, ``tcpa``, ``distance``),
    ``current`` (a current name or :class:`~auvctl.world.CurrentSpec`), ``reward`` and
    ``observation`` (dicts or config objects), or a whole ``config``; further keywords
    override scenario fields.  Action: Box[-1, 1]^3 -> thrust, rudder, stern plane.
    ``reset(seed=s)`` plays episode ``s`` of the scenario; later resets without a seed draw
    episode seeds from a generator seeded with ``s``.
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
        from auvctl.env.render import render_frame

        return render_frame(self.core, 0, np.array(self._trail).reshape(-1, 3))

    @property
    def episode_seed(self) -> int:
        """Seed of the episode being played."""
        return int(self.core.episode_seed[0])
