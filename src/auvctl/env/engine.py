"""The batched core of the AUV avoidance environment: N episodes stepped as arrays.

:class:`AUVAvoidCore` knows no gymnasium API; the single env, the gymnasium VectorEnv and
the SB3 VecEnv are thin wrappers around it, so they run identical episodes.  Each step:
map the normalised action to actuator commands, step the vehicles (compiled model) in
the current sampled at their positions, move the obstacles and the current's random
parts, then compute geometry, risk, observation, reward terms and termination.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from auvctl import kernels
from auvctl.env import layout
from auvctl.env.config import EnvConfig
from auvctl.env.evaluate import check_compiled_layout, env_evaluate
from auvctl.env.layout import OUTCOMES, REWARD_TERMS, RUNNING, observation_size
from auvctl.model import AUVModel, initial_state
from auvctl.model.mismatch import draw_plant
from auvctl.numerics import norm
from auvctl.risk import RiskConfig
from auvctl.sim import Simulator
from auvctl.world.currents import make_current
from auvctl.world.faults import ActuatorChannel
from auvctl.world.obstacles import ObstacleField
from auvctl.world.scenarios import Episode, generate_episode
from auvctl.world.sensing import CurrentEstimator
from auvctl.world.sonar import Perception

#: the arrays of the batch's state a snapshot holds, per part, listed explicitly; the
#: simulator's are ``sim.x``, ``sim.u``, ``sim.status`` and ``sim.t``
CORE_STATE = (
    "goal",
    "start",
    "los0",
    "t",
    "steps",
    "outcome",
    "prev_dist",
    "episode_seed",
    "vc",
    "vc_valid",
    "reward",
    "_terms",
    "min_clearance",
    "risk_max",
    "cti_max",
    "goal_dist",
    "clearance",
    "risk",
    "_obs",
    "_done",
    "_u",
)
#: arrays fixed by the configuration: a snapshot carries them and restore checks them
CORE_CONSTANTS = ("u_lo", "u_hi")


def kernel_parameters(config: EnvConfig, max_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The evaluation kernel's float and int parameter vectors (``auvctl.env.layout``)."""
    sc, rc, rk, oc = config.scenario, config.reward, config.risk_config, config.observation
    c = rk.cti
    lo, hi = sc.box.lo, sc.box.hi
    values = {
        "dt": sc.dt,
        "auv_radius": sc.auv_radius,
        "sensing_range": sc.sensing_range,
        "goal_radius": sc.goal_radius,
        "near_radius": sc.near_radius,
        **{f"lo_{a}": lo[j] for j, a in enumerate("xyz")},
        **{f"hi_{a}": hi[j] for j, a in enumerate("xyz")},
        **risk_parameters(rk),
        "r_goal": rc.r_goal,
        "r_near": rc.r_near,
        "lambda_1": rc.lambda_1,
        "progress": rc.progress,
        "lambda_c": rc.lambda_c,
        "lambda_v": rc.lambda_v,
        "k_v": rc.k_v,
        "v_ref": rc.v_ref,
        "rho_th": rc.rho_th,
        "lambda_2": rc.lambda_2,
        "r_collision": rc.r_collision,
        "r_left_workspace": rc.r_left_workspace,
        "r_numerical_failure": rc.r_numerical_failure,
        "r_timeout": rc.r_timeout,
        "clip": oc.clip,
        "scale_roll": layout.SCALE_ROLL,
        "scale_pitch": layout.SCALE_PITCH,
        "scale_surge": layout.SCALE_SURGE,
        "scale_goal": layout.SCALE_GOAL,
        "scale_rel_vel": layout.SCALE_REL_VEL,
        "scale_radius": layout.SCALE_RADIUS,
        "scale_current": layout.SCALE_CURRENT,
    }
    assert set(values) == set(layout.FLOAT_PARAMETERS), "kernel_parameters and layout differ"
    fp = np.array([float(values[k]) for k in layout.FLOAT_PARAMETERS])
    ints = {
        "risk": layout.RISK_IDS[config.risk],
        "cti_continuous": int(c.variant == "continuous"),
        "k_nearest": oc.k_nearest,
        "risk_in_obs": int(oc.risk_in_obs),
        "max_steps": max_steps,
    }
    ip = np.array([ints[k] for k in layout.INT_PARAMETERS], dtype=np.int64)
    return fp, ip


def risk_parameters(rk: RiskConfig) -> dict[str, float]:
    """The risk terms' entries of the float parameter vector, by name."""
    c = rk.cti
    return {
        "k1": c.k1,
        "k2": c.k2,
        "k3": c.k3,
        "rho_safe": c.rho_safe,
        "rho_max": c.rho_max,
        "dcpa_range": rk.dcpa_range,
        "tcpa_horizon": rk.tcpa_horizon,
        "tcpa_scale": rk.tcpa_scale,
        "distance_range": rk.distance_range,
    }


class AUVAvoidCore:
    """N environments as arrays.  ``reset_env(i, seed)`` starts episode ``seed`` in slot i;
    ``step(action)`` advances all slots; ``observe()`` builds observations."""

    def __init__(self, config: EnvConfig, n: int = 1, model: AUVModel | None = None) -> None:
        self.config = config
        sc = config.scenario
        self.n = n
        self.model = model or AUVModel()
        self.sim = Simulator(self.model, n=n, dt=sc.dt, plant=sc.mismatch.active)
        self.current = make_current(sc.current, n, sc.box)
        self._pursuit = sc.obstacles.pursuit_fraction > 0
        self.obstacles = ObstacleField(n, sc.slots, sc.box, pursuit=self._pursuit)
        self.estimator = CurrentEstimator(sc.current_knowledge, n, sc.dt)
        self.perception = Perception(sc.sonar, n, sc.slots, sc.dt)
        rate = self.model.params["delta_rate_max"]
        self.actuators = ActuatorChannel(sc.faults, n, sc.dt, rate if rate > 0 else math.inf)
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
        self.vc = np.zeros((n, 3))  # true current at the vehicle (NED m/s)
        self.vc_known = self.estimator.tell(self.vc)  # what controllers are told
        self.vc_valid = np.ones(n, dtype=bool)
        self.u_lo, self.u_hi = self.model.u_min, self.model.u_max
        self.reward = np.zeros(n)
        self._terms = np.zeros((n, len(REWARD_TERMS)))
        self.min_clearance = np.zeros(n)
        self.risk_max = np.zeros(n)
        self.cti_max = np.zeros(n)
        self.goal_dist = np.zeros(n)
        self.clearance = np.zeros((n, sc.slots))
        self.risk = np.zeros((n, sc.slots))
        self._obs = np.zeros((n, self.obs_dim))
        self._done = np.zeros((n, 2), dtype=bool)
        self._u = np.zeros((n, 3))
        self._fp, self._ip = kernel_parameters(config, self.max_steps)
        if self.perception.active:  # scratch of the perceived pass
            t = self.perception.tracks.shape[1]
            self._obs_truth = np.zeros((n, self.obs_dim))  # the truth pass's (unused) one
            self._scratch = {
                "prev": np.zeros(n), "reward": np.zeros(n),
                "terms": np.zeros((n, len(REWARD_TERMS))),
                "outcome": np.zeros(n, dtype=np.int64), "min_clear": np.zeros(n),
                "risk_max": np.zeros(n), "cti_max": np.zeros(n), "goal": np.zeros(n),
                "clear": np.zeros((n, t)), "risk": np.zeros((n, t)),
                "done": np.zeros((n, 2), dtype=bool),
            }  # fmt: skip
        check_compiled_layout()

    @property
    def step_limit(self) -> int:
        """Steps after which an episode ends as ``timeout`` (truncated)."""
        return int(self._ip[layout.IP_MAX_STEPS])

    def set_step_limit(self, steps: int | None) -> None:
        """End episodes as ``timeout`` after ``steps`` steps (None: the scenario's
        ``time_limit / dt``); the observation's elapsed-time entry follows it."""
        n = self.max_steps if steps is None else int(steps)
        if n < 1:
            raise ValueError(f"the step limit must be at least 1, got {steps}")
        self._ip[layout.IP_MAX_STEPS] = n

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
            ep.obs_pursue,
            oc.pursuit_turn_rate,
            oc.pursuit_range,
        )
        self.current.reset(i, ep.current_rng, sc.box)
        self.estimator.reset(i, ep.sensing_key)
        self.perception.reset(i, ep.sensing_key)
        if self.sim.plant is not None:  # this episode's perturbed plant
            g = np.random.default_rng(ep.plant_key)
            self.sim.plant[i] = draw_plant(self.model.params, sc.mismatch.level, g)
        self.actuators.reset(i, ep.fault_key, np.array([trim, 0.0, 0.0]))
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
        u = self.actuators.apply(self.action_to_input(action), self.sim.u, self.steps)
        dt = self.config.scenario.dt
        _, status = self.sim.step(u, self.vc)
        self.current.advance(dt)
        self.estimator.advance()
        self.obstacles.step(dt, self.sim.x[:, :3] if self._pursuit else None)
        kernels.advance_clock(self.t, self.steps, dt)
        self._evaluate(status, True)
        return self.reward, self._done[:, 0], self._done[:, 1]

    def _evaluate(self, status: np.ndarray, stepped: bool) -> None:
        vc, ok = self.current.sample(self.sim.x, self.t)
        np.copyto(self.vc, vc)
        np.copyto(self.vc_valid, ok)
        self.vc_known = self.estimator.tell(self.vc)
        ob = self.obstacles
        if self.perception.active:  # the observation from the tracks, the rest from the truth
            self._perceive(status, stepped)
            obs = self._obs_truth
        else:
            obs = self._obs
        env_evaluate(
            self.sim.x,
            self.vc_known,
            self.vc_valid,
            status,
            (ob.pos, ob.vel, ob.radius, ob.active),
            (self.goal, self.los0, self.prev_dist, self.steps),
            self._fp,
            self._ip,
            (
                obs,
                self.reward,
                self._terms,
                self.outcome,
                self.min_clearance,
                self.risk_max,
                self.cti_max,
                self.goal_dist,
                self.clearance,
                self.risk,
                self._done,
            ),
            stepped,
        )

    def _perceive(self, status: np.ndarray, stepped: bool) -> None:
        """Sonar and tracker, then the observation from the perceived obstacles (into
        ``_obs``; the perceived pass's other outputs are scratch)."""
        pc, sc = self.perception, self._scratch
        pc.sense(self.sim.x, self.obstacles, self.steps, stepped)
        np.copyto(sc["prev"], self.prev_dist)
        env_evaluate(
            self.sim.x,
            self.vc_known,
            self.vc_valid,
            status,
            (pc.pos, pc.vel, pc.radius, pc.seen),
            (self.goal, self.los0, sc["prev"], self.steps),
            self._fp,
            self._ip,
            (self._obs, sc["reward"], sc["terms"], sc["outcome"], sc["min_clear"],
             sc["risk_max"], sc["cti_max"], sc["goal"], sc["clear"], sc["risk"], sc["done"]),
            stepped,
        )  # fmt: skip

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
    def _parts(self) -> tuple[tuple[str, Any, tuple[str, ...], tuple[str, ...]], ...]:
        """(prefix, object, state fields, constant fields) of every part a snapshot holds."""
        ob, cur = self.obstacles, self.current
        return (
            ("core", self, CORE_STATE, CORE_CONSTANTS),
            ("obstacles", ob, ob.STATE, ob.CONSTANTS),
            ("current", cur, cur.STATE, cur.CONSTANTS),
            ("estimator", self.estimator, self.estimator.STATE, self.estimator.CONSTANTS),
            ("actuators", self.actuators, self.actuators.STATE, self.actuators.CONSTANTS),
            ("perception", self.perception, self.perception.STATE, self.perception.CONSTANTS),
        )

    def snapshot(self) -> dict[str, np.ndarray]:
        """The batch's state (simulator, obstacles, current, episode bookkeeping: the
        fields listed in ``CORE_STATE`` and each part's ``STATE``) and the configuration's
        arrays (``CONSTANTS``), for exact resumption of training."""
        out: dict[str, np.ndarray] = {
            "sim.x": self.sim.x.copy(),
            "sim.u": self.sim.u.copy(),
            "sim.status": self.sim.status.copy(),
            "sim.t": np.array([self.sim.t]),
        }
        if self.sim.plant is not None:
            out["sim.plant"] = self.sim.plant.copy()
        for prefix, obj, state, constants in self._parts():
            for k in state + constants:
                out[f"{prefix}.{k}"] = np.array(getattr(obj, k), copy=True)
        return out

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Inverse of :meth:`snapshot` (same configuration and batch size).  Refuses
        (ValueError) a snapshot with missing or unknown fields, a shape or dtype that
        differs, or configuration arrays that differ; nothing is changed then."""
        expected = {"sim.x", "sim.u", "sim.status", "sim.t"}
        if self.sim.plant is not None:
            expected.add("sim.plant")
            got = np.asarray(state.get("sim.plant", self.sim.plant))
            if got.shape != self.sim.plant.shape or got.dtype != self.sim.plant.dtype:
                raise ValueError(
                    f"snapshot field sim.plant is {got.dtype} {got.shape}, "
                    f"expected {self.sim.plant.dtype} {self.sim.plant.shape}"
                )
        for prefix, obj, fields, constants in self._parts():
            for k in fields + constants:
                key = f"{prefix}.{k}"
                expected.add(key)
                if key not in state:
                    continue
                have, got = getattr(obj, k), np.asarray(state[key])
                if have.shape != got.shape or have.dtype != got.dtype:
                    raise ValueError(
                        f"snapshot field {key} is {got.dtype} {got.shape}, "
                        f"expected {have.dtype} {have.shape}"
                    )
                if k in constants and not np.array_equal(have, got):
                    raise ValueError(
                        f"snapshot field {key} differs from this environment's configuration"
                    )
        missing, unknown = sorted(expected - set(state)), sorted(set(state) - expected)
        if missing or unknown:
            raise ValueError(
                f"snapshot does not match this environment: missing {missing or 'nothing'}, "
                f"unknown {unknown or 'nothing'}"
            )
        self.sim.reset(state["sim.x"], state["sim.u"])
        self.sim.status[:] = state["sim.status"]
        self.sim._any_failed = bool(np.any(self.sim.status))
        self.sim.t = float(np.asarray(state["sim.t"]).ravel()[0])
        if self.sim.plant is not None:
            self.sim.plant[:] = state["sim.plant"]
        for prefix, obj, fields, _ in self._parts():
            for k in fields:
                np.copyto(getattr(obj, k), state[f"{prefix}.{k}"])
        if self.perception.active:  # what info tells from the tracks (pings nothing again)
            self._perceive(self.sim.status, False)

    # ------------------------------------------------------------------ info
    def world_state(self, i: int) -> dict[str, Any]:
        """Structured world state of slot i (plain numpy arrays; NED m, m/s, rad)."""
        ob, pc = self.obstacles, self.perception
        # fixed-size arrays over the slots and a mask (auvctl.control.present drops the
        # padding), so gymnasium's vector environments can stack them
        truth_obstacles = {
            "pos": ob.pos[i].copy(),
            "vel": ob.vel[i].copy(),
            "radius": ob.radius[i].copy(),
            "active": ob.active[i].copy(),
        }
        if pc.active:  # what the vehicle perceives: its confirmed sonar tracks
            told = {"pos": pc.pos[i].copy(), "vel": pc.vel[i].copy(),
                    "radius": pc.radius[i].copy(), "active": pc.seen[i].copy()}  # fmt: skip
        else:
            told = truth_obstacles
        return {
            "t": float(self.t[i]),
            "auv_state": self.sim.x[i].copy(),
            "applied_input": self.actuators.reported(self.sim.u)[i].copy(),
            "goal": self.goal[i].copy(),
            "start": self.start[i].copy(),
            "obstacles": told,
            "current": self.vc_known[i].copy(),  # what the vehicle is told
            "current_valid": bool(self.vc_valid[i]),
            # the mission box's origin (lat, lon deg) in a current file, else (0, 0) with
            # origin_valid False (fixed types: no None or NaN in an info); a vehicle knows
            # where it is
            "origin": self._origin(i),
            "origin_valid": "origin_lat" in self._current_model(i),
            # what the vehicle can tell: from its tracks under sonar, else the truth
            "min_clearance": float(self._told("min_clear", self.min_clearance)[i]),
            "risk_max": float(self._told("risk_max", self.risk_max)[i]),
            "cti_max": float(self._told("cti_max", self.cti_max)[i]),
            "goal_distance": float(self.goal_dist[i]),
            "episode_seed": int(self.episode_seed[i]),
            # for the metrics only: the harness never passes it to a controller
            "truth": {
                "current": self.vc[i].copy(),
                "applied_input": self.sim.u[i].copy(),
                "obstacles": truth_obstacles,
                "current_model": self._current_model(i),
                "min_clearance": float(self.min_clearance[i]),
                "cti_max": float(self.cti_max[i]),
            },
        }

    def _current_model(self, i: int) -> dict[str, Any]:
        return self.current.describe(i)

    def _origin(self, i: int) -> np.ndarray:
        """(2,) float64 lat, lon (deg) of slot i's box origin; (0, 0) without a file."""
        d = self._current_model(i)
        if "origin_lat" not in d:
            return np.zeros(2)
        return np.array([d["origin_lat"], d["origin_lon"]])

    def _told(self, name: str, truth: np.ndarray) -> np.ndarray:
        return self._scratch[name] if self.perception.active else truth

    def info(self, i: int) -> dict[str, Any]:
        """The single-env ``info`` dict of slot i: outcome, reward terms, world state."""
        d = self.world_state(i)
        d["outcome"] = OUTCOMES[int(self.outcome[i])]
        d["cost"] = float(self.min_clearance[i] < self.config.reward.cost_margin)
        d["reward_terms"] = {k: float(self._terms[i, j]) for j, k in enumerate(REWARD_TERMS)}
        return d
