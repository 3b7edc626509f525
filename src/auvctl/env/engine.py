"""The batched core of the AUV avoidance environment: N episodes stepped as arrays.

:class:`AUVAvoidCore` knows no gymnasium API; the single env, the gymnasium VectorEnv and
the SB3 VecEnv are thin wrappers around it, so they run identical episodes.  Each step:
map the normalised action to actuator commands, step the vehicles (compiled model) in
the current sampled at their positions, move the obstacles and the current's random
parts, then compute geometry, risk, observation, reward terms and termination.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from auvctl import kernels
from auvctl.env.config import EnvConfig
from auvctl.model import AUVModel, initial_state
from auvctl.numerics import norm
from auvctl.sim import Simulator
from auvctl.world.currents import make_current
from auvctl.world.obstacles import ObstacleField
from auvctl.world.scenarios import Episode, generate_episode

OUTCOMES = (
    "running",
    "success",
    "collision",
    "timeout",
    "left_workspace",
    "numerical_failure",
    "invalid_current",
)
RUNNING, SUCCESS, COLLISION, TIMEOUT, LEFT, FAILURE, INVALID_CURRENT = range(7)

#: reward terms reported separately in ``info["reward_terms"]``
REWARD_TERMS = ("goal", "progress", "avoid", "heading", "terminal")

N_AUV_FEATURES = kernels.N_AUV
N_OBSTACLE_FEATURES = kernels.N_OBSF
N_CURRENT_FEATURES = 3


def _pack_parameters(config: EnvConfig, max_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's float and int parameter vectors (layout in :mod:`auvctl.kernels`)."""
    K = kernels
    sc, rc, rk, oc = config.scenario, config.reward, config.risk_config, config.observation
    fp = np.zeros(K.N_FP)
    fp[K.FP_DT], fp[K.FP_AUV_R], fp[K.FP_SENSE] = sc.dt, sc.auv_radius, sc.sensing_range
    fp[K.FP_GOAL_R], fp[K.FP_NEAR_R] = sc.goal_radius, sc.near_radius
    fp[K.FP_LO_X : K.FP_LO_Z + 1] = sc.box.lo
    fp[K.FP_HI_X : K.FP_HI_Z + 1] = sc.box.hi
    c = rk.cti
    fp[K.FP_K1], fp[K.FP_K2], fp[K.FP_K3] = c.k1, c.k2, c.k3
    fp[K.FP_RHO_SAFE], fp[K.FP_RHO_MAX] = c.rho_safe, c.rho_max
    fp[K.FP_DCPA_RANGE], fp[K.FP_TCPA_HORIZON] = rk.dcpa_range, rk.tcpa_horizon
    fp[K.FP_TCPA_SCALE], fp[K.FP_DIST_RANGE] = rk.tcpa_scale, rk.distance_range
    fp[K.FP_R_GOAL], fp[K.FP_R_NEAR], fp[K.FP_LAMBDA1] = rc.r_goal, rc.r_near, rc.lambda_1
    fp[K.FP_PROGRESS], fp[K.FP_LAMBDA_C], fp[K.FP_LAMBDA_V] = rc.progress, rc.lambda_c, rc.lambda_v
    fp[K.FP_KV], fp[K.FP_VREF], fp[K.FP_RHO_TH] = rc.k_v, rc.v_ref, rc.rho_th
    fp[K.FP_LAMBDA2], fp[K.FP_R_COLL] = rc.lambda_2, rc.r_collision
    fp[K.FP_R_LEFT], fp[K.FP_R_FAIL] = rc.r_left_workspace, rc.r_numerical_failure
    fp[K.FP_R_TIMEOUT], fp[K.FP_CLIP] = rc.r_timeout, oc.clip
    ip = np.zeros(K.N_IP, dtype=np.int64)
    ip[K.IP_RISK] = K.RISK_IDS[config.risk]
    ip[K.IP_CTI_CONT] = int(c.variant == "continuous")
    ip[K.IP_K_NEAR] = oc.k_nearest
    ip[K.IP_RISK_IN_OBS] = int(oc.risk_in_obs)
    ip[K.IP_MAX_STEPS] = max_steps
    return fp, ip


def observation_size(k_nearest: int) -> int:
    """Length of the observation vector for ``k_nearest`` obstacle slots."""
    return N_AUV_FEATURES + N_OBSTACLE_FEATURES * k_nearest + N_CURRENT_FEATURES


class AUVAvoidCore:
    """N environments as arrays.  ``reset_env(i, seed)`` starts episode ``seed`` in slot i;
    ``step(action)`` advances all slots; ``observe()`` builds observations."""

    def __init__(self, config: EnvConfig, n: int = 1, model: AUVModel | None = None) -> None:
        self.config = config
        sc = config.scenario
        self.n = n
        self.model = model or AUVModel()
        self.sim = Simulator(self.model, n=n, dt=sc.dt)
        self.current = make_current(sc.current, n, sc.box)
        self.obstacles = ObstacleField(n, sc.k_max, sc.box)
        self.max_steps = round(sc.time_limit / sc.dt)
        self.obs_dim = observation_size(config.observation.k_nearest)
        self.goal = np.zeros((n, 3))
        self.start = np.zeros((n, 3))
        self.los0 = np.zeros(n)
        self.t = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)
        self.outcome = np.zeros(n, dtype=np.int64)
        self.prev_dist = np.zeros(n)
        self.episode_seed = np.zeros(n, dtype=np.int64)
        self.vc = np.zeros((n, 3))
        self.vc_valid = np.ones(n, dtype=bool)
        self.u_lo, self.u_hi = self.model.u_min, self.model.u_max
        self.reward = np.zeros(n)
        self._terms = np.zeros((n, len(REWARD_TERMS)))
        self.min_clearance = np.zeros(n)
        self.risk_max = np.zeros(n)
        self.cti_max = np.zeros(n)
        self.goal_dist = np.zeros(n)
        self.clearance = np.zeros((n, sc.k_max))
        self.risk = np.zeros((n, sc.k_max))
        self._obs = np.zeros((n, self.obs_dim))
        self._done = np.zeros((n, 2), dtype=bool)
        self._u = np.zeros((n, 3))
        self._fp, self._ip = _pack_parameters(config, self.max_steps)

    # ------------------------------------------------------------------ reset
    def reset_env(self, i: int, seed: int) -> Episode:
        """Start episode ``seed`` in slot i (world from the seed alone).  Call
        :meth:`refresh` once after resetting slots: it samples the current and builds the
        observations of every slot."""
        sc = self.config.scenario
        ep = generate_episode(sc, seed)
        x0 = initial_state(*ep.start, psi=ep.psi0, u0=ep.u0)
        mask = np.zeros(self.n, dtype=bool)
        mask[i] = True
        trim = self.model.trim_thrust(ep.u0)
        self.sim.reset(x0, u0=np.array([trim, 0.0, 0.0]), mask=mask)
        oc = sc.obstacles
        self.obstacles.set_env(
            i,
            ep.obs_pos,
            ep.obs_radius,
            ep.obs_speed,
            ep.obs_heading,
            ep.obs_elev,
            oc.heading_sigma,
            oc.elev_sigma,
            oc.elev_max,
            ep.obstacle_key,
        )
        self.current.reset(i, ep.current_rng, sc.box)
        self.goal[i], self.start[i], self.los0[i] = ep.goal, ep.start, ep.los0
        self.t[i] = 0.0
        self.steps[i] = 0
        self.outcome[i] = RUNNING
        self.prev_dist[i] = norm(ep.goal - ep.start)
        self.episode_seed[i] = ep.seed
        self._terms[i] = 0.0
        self.reward[i] = 0.0
        return ep

    # ------------------------------------------------------------------- step
    def action_to_input(self, action: np.ndarray) -> np.ndarray:
        """Normalised actions (N, 3) in [-1, 1] -> [thrust N, rudder rad, stern rad].

        Finite values outside [-1, 1] are clipped; NaN and +-inf are rejected, and so is any
        other shape than (N, 3) or a non-numeric array (ValueError)."""
        if (
            isinstance(action, np.ndarray)
            and action.dtype == np.float64
            and action.shape == (self.n, 3)
        ):
            a = action
        else:
            a = np.asarray(action)
            if a.dtype.kind not in "fiu":
                raise ValueError(f"actions must be numbers, got an array of dtype {a.dtype}")
            if a.shape != (self.n, 3):
                raise ValueError(f"actions must have shape ({self.n}, 3), got {a.shape}")
            a = a.astype(np.float64)
        bad = kernels.map_action(a, self.u_lo, self.u_hi, self._u)
        if bad >= 0:
            raise ValueError(
                f"action is not finite (environment {bad // 3}, component {bad % 3}); "
                "actions must be finite numbers in [-1, 1]"
            )
        return self._u

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every slot by one step; returns (reward, terminated, truncated)."""
        u = self.action_to_input(action)
        dt = self.config.scenario.dt
        _, status = self.sim.step(u, self.vc)
        self.current.advance(dt)
        self.obstacles.step(dt)
        kernels.advance_clock(self.t, self.steps, dt)
        self._evaluate(status, True)
        return self.reward, self._done[:, 0], self._done[:, 1]

    def _evaluate(self, status: np.ndarray, stepped: bool) -> None:
        vc, ok = self.current.sample(self.sim.x, self.t)
        np.copyto(self.vc, vc)
        np.copyto(self.vc_valid, ok)
        ob = self.obstacles
        kernels.env_evaluate(
            self.sim.x,
            self.vc,
            self.vc_valid,
            status,
            ob.pos,
            ob.vel,
            ob.radius,
            ob.active,
            self.goal,
            self.los0,
            self.prev_dist,
            self.steps,
            self._fp,
            self._ip,
            self._obs,
            self.reward,
            self._terms,
            self.outcome,
            self.min_clearance,
            self.risk_max,
            self.goal_dist,
            self.clearance,
            self.risk,
            self._done,
            stepped,
            self.cti_max,
        )

    def refresh(self) -> None:
        """Recompute observations, geometry and outcome without stepping (after resets)."""
        self._evaluate(self.sim.status, False)

    @property
    def terms(self) -> dict[str, np.ndarray]:
        """Reward terms of the last step, by name (arrays (N,))."""
        return {k: self._terms[:, j] for j, k in enumerate(REWARD_TERMS)}

    def observe(self) -> np.ndarray:
        """Observations (N, obs_dim) float32 of the last evaluation (docs/environment.md)."""
        return self._obs.astype(np.float32)

    # --------------------------------------------------------------- snapshot
    def snapshot(self) -> dict[str, np.ndarray]:
        """Every array of the batch's state (simulator, obstacles, current, episode
        bookkeeping), for exact resumption of training."""
        out: dict[str, np.ndarray] = {
            "sim.x": self.sim.x.copy(),
            "sim.u": self.sim.u.copy(),
            "sim.status": self.sim.status.copy(),
            "sim.t": np.array([self.sim.t]),
        }
        for prefix, obj in (
            ("core", self),
            ("obstacles", self.obstacles),
            ("current", self.current),
        ):
            for k, v in vars(obj).items():
                if isinstance(v, np.ndarray) and not k.startswith("_fp") and k not in ("_ip",):
                    out[f"{prefix}.{k}"] = v.copy()
        return out

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Inverse of :meth:`snapshot` (same configuration and batch size)."""
        self.sim.reset(state["sim.x"], state["sim.u"])
        self.sim.status[:] = state["sim.status"]
        self.sim._any_failed = bool(np.any(self.sim.status))
        self.sim.t = float(np.asarray(state["sim.t"]).ravel()[0])
        for prefix, obj in (
            ("core", self),
            ("obstacles", self.obstacles),
            ("current", self.current),
        ):
            for k, v in vars(obj).items():
                key = f"{prefix}.{k}"
                if isinstance(v, np.ndarray) and key in state:
                    if v.shape != state[key].shape:
                        raise ValueError(
                            f"snapshot field {key} has shape {state[key].shape}, expected {v.shape}"
                        )
                    np.copyto(v, state[key])

    # ------------------------------------------------------------------ info
    def world_state(self, i: int) -> dict[str, Any]:
        """Structured world state of slot i (plain numpy arrays; NED m, m/s, rad)."""
        ob = self.obstacles
        m = int(ob.count[i])
        return {
            "t": float(self.t[i]),
            "auv_state": self.sim.x[i].copy(),
            "applied_input": self.sim.u[i].copy(),
            "goal": self.goal[i].copy(),
            "start": self.start[i].copy(),
            "obstacles": {
                "pos": ob.pos[i, :m].copy(),
                "vel": ob.vel[i, :m].copy(),
                "radius": ob.radius[i, :m].copy(),
            },
            "current": self.vc[i].copy(),
            "current_valid": bool(self.vc_valid[i]),
            "min_clearance": float(self.min_clearance[i]),
            "risk_max": float(self.risk_max[i]),
            "cti_max": float(self.cti_max[i]),
            "goal_distance": float(self.goal_dist[i]),
            "episode_seed": int(self.episode_seed[i]),
        }

    def info(self, i: int) -> dict[str, Any]:
        """The single-env ``info`` dict of slot i: outcome, reward terms, world state."""
        d = self.world_state(i)
        d["outcome"] = OUTCOMES[int(self.outcome[i])]
        d["reward_terms"] = {k: float(self._terms[i, j]) for j, k in enumerate(REWARD_TERMS)}
        return d
