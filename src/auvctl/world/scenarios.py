"""The paper's three scenarios (Sec. 5) as data, and the seeded episode generator.

Every value the paper leaves open is chosen here and justified in docs/scenarios.md.
An episode is a pure function of (scenario, episode seed): the world never depends on
the controller (common random numbers across methods).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auvctl.numerics import dot, norm
from auvctl.world.currents import CurrentSpec
from auvctl.world.faults import ActuatorFaults
from auvctl.world.geometry import Box
from auvctl.world.plant import PlantMismatch
from auvctl.world.sensing import CurrentKnowledge
from auvctl.world.sonar import SonarConfig


@dataclass(frozen=True)
class ObstacleConfig:
    """How a scenario's obstacles are drawn (SI units; angles rad)."""

    count: tuple[int, int] = (6, 8)  # inclusive range
    radius: tuple[float, float] = (1.5, 4.0)  # m
    speed: tuple[float, float] = (0.0, 0.0)  # m/s
    heading_sigma: float = 0.0  # rad/sqrt(s), heading random walk
    elev_sigma: float = 0.0  # rad/sqrt(s), elevation random walk
    elev_max: float = math.radians(15.0)  # rad, |elevation| of the velocity
    on_path_fraction: float = 0.6  # share placed on and near the start-goal line
    path_offset_sigma: float = 3.0  # m, offset from the line (3-D, normal to it)
    path_span: tuple[float, float] = (0.2, 0.85)  # fraction of the line where they sit
    intercept_fraction: float = 0.0  # share of moving ones aimed to meet the AUV on its path
    # --- the hard tier (docs/scenarios.md); all off by default
    pursuit_fraction: float = 0.0  # share of moving ones that steer toward the vehicle
    pursuit_turn_rate: float = 0.1  # rad/s, heading and elevation
    pursuit_range: float = 25.0  # m: they pursue once the vehicle is this close
    gate_gap: float = 0.0  # m: surface gap of a two-sphere gate across the path (0: none)
    gate_radius: tuple[float, float] = (5.0, 7.0)  # m, each of the two spheres
    gate_at: tuple[float, float] = (0.35, 0.65)  # fraction of the start-goal line

    def __post_init__(self) -> None:
        def bad(what: str) -> None:
            raise ValueError(f"obstacles: {what}")

        finite = all(
            math.isfinite(v)
            for v in (self.pursuit_fraction, self.pursuit_turn_rate, self.pursuit_range,
                      self.gate_gap, *self.gate_radius, *self.gate_at)
        )  # fmt: skip
        if not finite:
            bad("pursuit and gate settings must be finite numbers")
        if not 0 <= self.pursuit_fraction <= 1:
            bad("pursuit_fraction must be between 0 and 1")
        if self.pursuit_turn_rate < 0 or self.pursuit_range < 0:
            bad("pursuit_turn_rate (rad/s) and pursuit_range (m) must be >= 0")
        if self.gate_gap < 0 or not 0 < self.gate_radius[0] <= self.gate_radius[1]:
            bad("gate_gap must be >= 0 m and gate_radius a range 0 < low <= high m")
        if not 0 < self.gate_at[0] <= self.gate_at[1] < 1:
            bad("gate_at must be a range of fractions 0 < low <= high < 1 of the path")

    @property
    def n_gate(self) -> int:
        """Obstacle slots the gate takes (0 or 2)."""
        return 2 if self.gate_gap > 0 else 0


@dataclass(frozen=True)
class Scenario:
    """One evaluation scenario.  Distances m, times s, speeds m/s, angles rad."""

    name: str
    description: str
    obstacles: ObstacleConfig
    box: Box = field(default_factory=Box)
    dt: float = 0.1
    time_limit: float = 200.0
    start_goal_distance: tuple[float, float] = (75.0, 85.0)
    depth: tuple[float, float] = (10.0, 40.0)
    max_depth_change: float = 10.0
    goal_radius: float = 5.0  # d_g (m): ~3 vehicle lengths, a third of the turning circle
    near_radius: float = 10.0  # d_n
    sensing_range: float = 20.0  # surface clearance within which obstacles are detected
    auv_radius: float = 0.8  # bounding sphere of the 1.6 m REMUS 100
    start_speed: tuple[float, float] = (0.8, 1.2)
    start_heading_error: float = math.radians(30.0)
    nominal_speed: float = 1.5  # for aiming intercepting obstacles
    clearance_start_goal: float = 5.0  # min obstacle clearance from start and goal at t = 0
    current: CurrentSpec = field(default_factory=CurrentSpec)
    k_max: int = 8  # obstacle slots per environment, at least (see ``slots``)
    # what controllers are told of the current (auvctl.world.sensing); the paper: the truth
    current_knowledge: CurrentKnowledge = field(default_factory=CurrentKnowledge)
    faults: ActuatorFaults = field(default_factory=ActuatorFaults)  # auvctl.world.faults
    # the plant's departure from the nominal model (auvctl.model.mismatch); controllers
    # keep the nominal model
    mismatch: PlantMismatch = field(default_factory=PlantMismatch)
    # what the vehicle perceives of the obstacles (auvctl.world.sonar); the paper: the truth
    sonar: SonarConfig = field(default_factory=SonarConfig)

    def __post_init__(self) -> None:
        for name in ("dt", "time_limit", "sensing_range", "auv_radius", "nominal_speed"):
            v = getattr(self, name, 1.0)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(
                    f"scenario {self.name}: {name} must be a positive number, got {v!r}"
                )
        if self.time_limit / self.dt > 10_000_000:
            raise ValueError(f"scenario {self.name}: time_limit / dt exceeds 10,000,000 steps")
        lo, hi = self.obstacles.count
        if not (isinstance(self.k_max, int) and self.k_max >= 1 and 0 <= lo <= hi):
            raise ValueError(
                f"scenario {self.name}: k_max must be a whole number >= 1 and obstacles.count "
                f"a range 0 <= low <= high, got {self.k_max} and {self.obstacles.count}"
            )
        lag = self.faults.delay / self.dt
        if abs(lag - round(lag)) > 1e-9:
            raise ValueError(
                f"scenario {self.name}: faults.delay {self.faults.delay} s must be a whole "
                f"number of {self.dt} s steps"
            )

    @property
    def slots(self) -> int:
        """Obstacle slots per environment: ``k_max``, or more where the obstacles and a
        gate need them."""
        return max(self.k_max, self.obstacles.count[1] + self.obstacles.n_gate)

    def with_overrides(self, **kw: Any) -> Scenario:
        """A copy with fields replaced (``obstacles``, ``current_knowledge``, ``faults`` and
        ``mismatch`` may be given as a dict of fields)."""
        if isinstance(kw.get("obstacles"), dict):
            kw["obstacles"] = dataclasses.replace(self.obstacles, **kw["obstacles"])
        if isinstance(kw.get("current"), str):
            kw["current"] = CurrentSpec(kw["current"])
        for name in ("current_knowledge", "faults", "mismatch", "sonar"):
            if isinstance(kw.get(name), dict):
                kw[name] = dataclasses.replace(getattr(self, name), **kw[name])
        return dataclasses.replace(self, **kw)

    def as_dict(self) -> dict[str, Any]:
        """Plain data (for ``auvctl scenarios`` and config hashes)."""
        return dataclasses.asdict(self)


SCENARIOS: dict[str, Scenario] = {
    "static": Scenario(
        name="static",
        description="fixed obstacles on and near the path",
        obstacles=ObstacleConfig(count=(6, 8), radius=(1.5, 4.0), on_path_fraction=0.6),
    ),
    "low-speed": Scenario(
        name="low-speed",
        description="obstacles drifting at 0.1-0.4 m/s, slowly turning",
        obstacles=ObstacleConfig(
            count=(6, 8),
            radius=(1.0, 3.0),
            speed=(0.1, 0.4),
            heading_sigma=0.05,
            elev_sigma=0.01,
            on_path_fraction=0.6,
            intercept_fraction=0.0,
        ),
    ),
    "high-speed": Scenario(
        name="high-speed",
        description="obstacles at 0.8-1.5 m/s, random-walk headings, half on intercept courses",
        obstacles=ObstacleConfig(
            count=(6, 8),
            radius=(1.0, 2.5),
            speed=(0.8, 1.5),
            heading_sigma=0.08,
            elev_sigma=0.02,
            on_path_fraction=0.6,
            intercept_fraction=0.5,
        ),
    ),
}


def get_scenario(name: str) -> Scenario:
    """The scenario registered under ``name`` (``static``, ``low-speed``, ``high-speed``)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}") from None


@dataclass
class Episode:
    """Everything that defines an episode's world at t = 0."""

    seed: int
    start: np.ndarray  # (3,) NED m
    goal: np.ndarray  # (3,)
    psi0: float  # rad, initial heading
    u0: float  # m/s, initial surge speed
    obs_pos: np.ndarray  # (m, 3)
    obs_radius: np.ndarray  # (m,)
    obs_speed: np.ndarray  # (m,)
    obs_heading: np.ndarray  # (m,)
    obs_elev: np.ndarray  # (m,)
    obstacle_key: int
    current_rng: np.random.Generator
    obs_pursue: np.ndarray | None = None  # (m,) bool: pursuers (None: none)
    sensing_key: int = 0  # seeds what the vehicle is told (auvctl.world.sensing)
    fault_key: int = 0  # seeds its actuator faults (auvctl.world.faults)
    plant_key: int = 0  # seeds its plant's mismatch (auvctl.model.mismatch)

    @property
    def los0(self) -> float:
        """Initial line-of-sight angle psi_LOS0 = atan2(y_goal - y_start, x_goal - x_start)."""
        d = self.goal - self.start
        return math.atan2(d[1], d[0])


def _clearance(p: np.ndarray, r: float, q: np.ndarray, auv_r: float) -> float:
    return norm(p - q) - r - auv_r


def _gate(
    sc: Scenario, start: np.ndarray, goal: np.ndarray, g: np.random.Generator
) -> tuple[list[np.ndarray], list[float]]:
    """The gate's two static spheres (centres NED m, radii m), ``gate_gap`` m apart at
    their surfaces, the start-goal line through the middle of the gap, the pair's axis at
    a random angle about the line (horizontal where a tilted one would leave the box), as
    far from start and goal as every obstacle (ValueError where no gate fits)."""
    oc, box = sc.obstacles, sc.box
    if not oc.gate_gap > 0:
        return [], []
    path = goal - start
    unit = path / norm(path)
    f, r, ang = g.uniform(*oc.gate_at), g.uniform(*oc.gate_radius), g.uniform(0, math.pi)
    centre = start + f * path
    n1 = np.array([-unit[1], unit[0], 0.0])
    n1 /= norm(n1)
    n2 = np.cross(unit, n1)
    for a in (ang, 0.0):
        d = (math.cos(a) * n1 + math.sin(a) * n2) * (r + 0.5 * oc.gate_gap)
        pair = [centre + d, centre - d]
        inside = all(np.all(p >= box.lo + r) and np.all(p <= box.hi - r) for p in pair)
        clear = all(
            _clearance(p, r, q, sc.auv_radius) >= sc.clearance_start_goal
            for p in pair
            for q in (start, goal)
        )
        if inside and clear:
            return pair, [r, r]
    raise ValueError(
        f"scenario {sc.name}: no room for the gate (radius {r:.1f} m) in the box; "
        "use a larger box, smaller gate_radius or gate_at nearer the middle"
    )


def _pursuers(oc: ObstacleConfig, speed: list[float], g: np.random.Generator) -> np.ndarray | None:
    """Which moving obstacles pursue the vehicle (None where the scenario has none)."""
    if not oc.pursuit_fraction > 0:
        return None
    return np.array([s > 0 and g.random() < oc.pursuit_fraction for s in speed], dtype=bool)


def generate_episode(sc: Scenario, seed: int) -> Episode:
    """The world of episode ``seed`` of scenario ``sc`` (deterministic in both)."""
    ss = np.random.SeedSequence(int(seed))
    # children 4-7 for sensing, faults, the hard tier and the plant: the first three are
    # those spawn(3) gives, so adding them changed no world
    g_geo, g_obs, g_cur, g_sense, g_fault, g_hard, g_plant = (
        np.random.default_rng(s) for s in ss.spawn(7)
    )
    box = sc.box
    # start and goal, about 80 m apart across the box centre
    for _ in range(1000):
        ang = g_geo.uniform(0, 2 * math.pi)
        length = g_geo.uniform(*sc.start_goal_distance)
        mid = box.centre[:2] + g_geo.uniform(-5, 5, 2)
        zs = g_geo.uniform(*sc.depth)
        zg = float(
            np.clip(zs + g_geo.uniform(-sc.max_depth_change, sc.max_depth_change), *sc.depth)
        )
        horiz = math.sqrt(max(length**2 - (zg - zs) ** 2, 1.0))
        d = np.array([math.cos(ang), math.sin(ang)]) * horiz / 2
        start = np.array([*(mid - d), zs])
        goal = np.array([*(mid + d), zg])
        margin = np.array([5.0, 5.0, 0.0])
        if (
            np.all(start >= box.lo + margin)
            and np.all(start <= box.hi - margin)
            and np.all(goal >= box.lo + margin)
            and np.all(goal <= box.hi - margin)
        ):
            break
    else:  # pragma: no cover - the box is checked to be large enough in tests
        raise RuntimeError(f"scenario {sc.name}: could not place start and goal in the box")
    los = math.atan2(goal[1] - start[1], goal[0] - start[0])
    psi0 = los + g_geo.uniform(-sc.start_heading_error, sc.start_heading_error)
    u0 = g_geo.uniform(*sc.start_speed)

    oc = sc.obstacles
    m = int(g_obs.integers(oc.count[0], oc.count[1] + 1))
    path = goal - start
    plen = norm(path)
    unit = path / plen
    pos, rad = _gate(sc, start, goal, g_hard)
    spd, hdg, elv = [0.0] * len(pos), [0.0] * len(pos), [0.0] * len(pos)
    for _ in range(m):
        r = g_obs.uniform(*oc.radius)
        s = g_obs.uniform(*oc.speed) if oc.speed[1] > 0 else 0.0
        for _attempt in range(200):
            h = g_obs.uniform(-math.pi, math.pi)
            e = g_obs.uniform(-oc.elev_max, oc.elev_max) if s > 0 else 0.0
            if g_obs.random() < oc.on_path_fraction:
                f = g_obs.uniform(*oc.path_span)
                off = g_obs.normal(0.0, oc.path_offset_sigma, 3)
                off -= unit * dot(off, unit)  # normal to the path
                p = start + f * path + off
                if s > 0 and g_obs.random() < oc.intercept_fraction:
                    # be at p when the AUV, at its nominal speed, gets there
                    t_meet = f * plen / sc.nominal_speed
                    v = s * np.array(
                        [math.cos(e) * math.cos(h), math.cos(e) * math.sin(h), math.sin(e)]
                    )
                    p = p - v * t_meet
            else:
                p = g_obs.uniform(box.lo, box.hi)
            inside = np.all(p >= box.lo + r) and np.all(p <= box.hi - r)
            clear = (
                _clearance(p, r, start, sc.auv_radius) >= sc.clearance_start_goal
                and _clearance(p, r, goal, sc.auv_radius) >= sc.clearance_start_goal
            )
            apart = all(norm(p - q) >= r + rq + 1.0 for q, rq in zip(pos, rad, strict=True))
            if inside and clear and apart:
                break
        else:
            continue  # no room for this one: fewer obstacles this episode
        pos.append(p)
        rad.append(r)
        spd.append(s)
        hdg.append(h)
        elv.append(e)
    return Episode(
        seed=int(seed),
        start=start,
        goal=goal,
        psi0=psi0,
        u0=u0,
        obs_pos=np.array(pos).reshape(-1, 3),
        obs_radius=np.array(rad),
        obs_speed=np.array(spd),
        obs_heading=np.array(hdg),
        obs_elev=np.array(elv),
        obstacle_key=int(g_obs.integers(0, 2**63)),
        current_rng=g_cur,
        obs_pursue=_pursuers(oc, spd, g_hard),
        sensing_key=int(g_sense.integers(0, 2**63)),
        fault_key=int(g_fault.integers(0, 2**63)),
        plant_key=int(g_plant.integers(0, 2**63)),
    )
