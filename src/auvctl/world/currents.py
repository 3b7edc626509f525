"""Ocean-current models, batched over environments.

Every model serves N environments at once: ``reset(i, rng, box)`` draws environment i's
parameters for a new episode (from that episode's generator only), ``advance(dt)`` moves
time-dependent random parts one step, and ``sample(pos, t)`` returns the current (N, 3) in
NED (m/s) at the N AUV positions and a validity flag (N,): False where the current is
unknown (land or no data), which the environment reports instead of assuming zero.

Models (selected by name, :func:`make_current`):

* ``none`` and ``uniform`` -- a constant vector.
* ``synthetic`` (default) -- Lamb-Oseen vortex with depth decay + uniform drift with depth
  shear + M2 tidal oscillation + first-order Gauss-Markov fluctuation (Fossen 2011,
  Sec. 8.3; exact Ornstein-Uhlenbeck update).  Typical speeds 0.1-0.5 m/s.
* ``cmems-scs`` -- real surface geostrophic current at a random wet point of the committed
  South China Sea sample (CMEMS, 2019-02-23), extended to depth by ``exp(-z / H)``.
* ``netcdf`` -- any gridded NetCDF file (:mod:`auvctl.world.netcdf`), the mission box placed
  at a fixed or random wet location.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.world.geometry import Box
from auvctl.world.netcdf import (
    EARTH_RADIUS_M,
    CurrentFileError,
    CurrentGrid,
    load_current_grid,
    sample_grid,
)

M2_PERIOD_S = 12.4206012 * 3600.0  # principal lunar semi-diurnal tide


class CurrentModel(ABC):
    """Currents for N environments (NED, m/s)."""

    name: str = "current"
    #: arrays a snapshot restores (``AUVAvoidCore.snapshot``), and arrays it only checks
    STATE: tuple[str, ...] = ()
    CONSTANTS: tuple[str, ...] = ()

    def __init__(self, n: int) -> None:
        self.n = n

    @abstractmethod
    def reset(self, i: int, rng: np.random.Generator, box: Box) -> None:
        """Draw environment i's current for a new episode."""

    def advance(self, dt: float) -> None:  # noqa: B027 - optional hook
        """Advance random fluctuations by ``dt`` seconds (deterministic models: nothing)."""

    @abstractmethod
    def sample(self, pos: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Current (N, 3) NED m/s at positions (N, 3) NED m and times (N,) s; valid flags (N,)."""

    def describe(self, i: int) -> dict[str, Any]:
        """Plain-data description of environment i's current (for logs and info)."""
        return {"model": self.name}


class UniformCurrent(CurrentModel):
    """The same constant current (NED, m/s) everywhere, in every episode."""

    name = "uniform"
    CONSTANTS = ("velocity", "_out", "_valid")

    def __init__(self, n: int, velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        super().__init__(n)
        v = np.asarray(velocity, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError("uniform current needs three finite components (NED, m/s)")
        self.velocity = v
        self._out = np.tile(v, (n, 1))
        self._valid = np.ones(n, dtype=bool)

    def reset(self, i: int, rng: np.random.Generator, box: Box) -> None:
        pass

    def sample(self, pos: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._out, self._valid

    def describe(self, i: int) -> dict[str, Any]:
        return {"model": self.name, "velocity": self.velocity.tolist()}


@dataclass(frozen=True)
class SyntheticCurrentConfig:
    """Ranges the synthetic field's per-episode parameters are drawn from (uniformly)."""

    drift_speed: tuple[float, float] = (0.05, 0.25)  # m/s, horizontal, random direction
    shear: tuple[float, float] = (-0.004, 0.004)  # 1/s: drift changes by shear * (z - 25 m)
    vortex_speed: tuple[float, float] = (0.05, 0.2)  # m/s, peak azimuthal speed
    vortex_core: tuple[float, float] = (20.0, 60.0)  # m, Lamb-Oseen core radius r_c
    vortex_depth_decay: float = 60.0  # m, e-folding depth of the vortex
    tide_amplitude: tuple[float, float] = (0.0, 0.08)  # m/s, M2, random direction and phase
    gm_sigma: tuple[float, float, float] = (0.03, 0.03, 0.005)  # m/s, stationary std per axis
    gm_tau: float = 60.0  # s, Gauss-Markov correlation time
    z_ref: float = 25.0  # m, depth where the drift equals its drawn speed


class SyntheticCurrent(CurrentModel):
    """Vortex + sheared drift + tide + Gauss-Markov fluctuation, seeded per episode.

    ``v(p, t) = v_vortex(p) e^{-z/H_v} + v_drift (1 + s (z - z_ref)) + a_tide sin(w t + phi)
    + b(t)`` with the Lamb-Oseen azimuthal speed ``Gamma / (2 pi r) (1 - exp(-r^2 / r_c^2))``
    and ``b`` a first-order Gauss-Markov process updated exactly:
    ``b_{k+1} = b_k e^{-dt/tau} + sigma sqrt(1 - e^{-2 dt/tau}) xi_k`` (Fossen 2011, Sec. 8.3).
    """

    name = "synthetic"

    STATE = (
        "centre",
        "gamma",
        "core2",
        "drift",
        "shear",
        "tide",
        "tide_phase",
        "gm",
        "key",
        "step_count",
        "_out",
        "_valid",
    )
    CONSTANTS = ("_sigma",)

    def __init__(self, n: int, config: SyntheticCurrentConfig | None = None) -> None:
        super().__init__(n)
        self.cfg = config or SyntheticCurrentConfig()
        self.centre = np.zeros((n, 2))
        self.gamma = np.zeros(n)  # circulation m^2/s, signed
        self.core2 = np.ones(n)
        self.drift = np.zeros((n, 3))
        self.shear = np.zeros(n)
        self.tide = np.zeros((n, 3))
        self.tide_phase = np.zeros(n)
        self.gm = np.zeros((n, 3))
        self.key = np.zeros(n, dtype=np.uint64)
        self.step_count = np.zeros(n, dtype=np.int64)
        self._sigma = np.asarray(self.cfg.gm_sigma, dtype=float)
        self._out = np.zeros((n, 3))
        self._valid = np.ones(n, dtype=bool)

    def reset(self, i: int, rng: np.random.Generator, box: Box) -> None:
        c = self.cfg
        self.centre[i] = rng.uniform(box.lo[:2], box.hi[:2])
        rc = rng.uniform(*c.vortex_core)
        vmax = rng.uniform(*c.vortex_speed)
        # peak of the Lamb-Oseen profile: 0.6382 Gamma / (2 pi r_c) at r = 1.1209 r_c
        self.gamma[i] = rng.choice([-1.0, 1.0]) * vmax * 2 * math.pi * rc / 0.638173
        self.core2[i] = rc * rc
        ang = rng.uniform(0, 2 * math.pi)
        self.drift[i] = rng.uniform(*c.drift_speed) * np.array([math.cos(ang), math.sin(ang), 0.0])
        self.shear[i] = rng.uniform(*c.shear)
        ang = rng.uniform(0, 2 * math.pi)
        self.tide[i] = rng.uniform(*c.tide_amplitude) * np.array(
            [math.cos(ang), math.sin(ang), 0.0]
        )
        self.tide_phase[i] = rng.uniform(0, 2 * math.pi)
        self.gm[i] = rng.normal(0.0, self._sigma)  # start in the stationary distribution
        self.key[i] = rng.integers(0, 2**63, dtype=np.uint64)
        self.step_count[i] = 0

    def advance(self, dt: float) -> None:
        from auvctl.kernels import gauss_markov_advance

        # noise keyed by (episode, step): independent of the batch an episode runs in
        gauss_markov_advance(
            self.gm, self._sigma, math.exp(-dt / self.cfg.gm_tau), self.key, self.step_count
        )

    def sample(self, pos: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from auvctl.kernels import synthetic_sample

        synthetic_sample(
            np.ascontiguousarray(pos),
            np.asarray(t, dtype=float),
            self.centre,
            self.gamma,
            self.core2,
            self.drift,
            self.shear,
            self.tide,
            self.tide_phase,
            self.gm,
            self.cfg.vortex_depth_decay,
            self.cfg.z_ref,
            M2_PERIOD_S,
            self._out,
        )
        return self._out, self._valid

    def describe(self, i: int) -> dict[str, Any]:
        return {
            "model": self.name,
            "vortex_centre": self.centre[i].tolist(),
            "vortex_circulation": float(self.gamma[i]),
            "vortex_core": math.sqrt(self.core2[i]),
            "drift": self.drift[i].tolist(),
            "shear": float(self.shear[i]),
            "tide": self.tide[i].tolist(),
        }


class GriddedCurrent(CurrentModel):
    """Currents from a :class:`~auvctl.world.netcdf.CurrentGrid`.

    The mission box's origin (local x = y = 0) sits at ``origin`` (lat, lon in deg), or,
    with ``origin="random"``, at a random point of a wet cell whose neighbours are wet too,
    drawn per episode.  Local metres map to degrees on a sphere of radius 6371 km.
    ``start_time`` (s) offsets the episode clock into the file's time axis.
    """

    name = "netcdf"
    STATE = ("origin",)
    CONSTANTS = ("_cells",)

    def __init__(
        self,
        n: int,
        grid: CurrentGrid,
        origin: tuple[float, float] | str = "random",
        depth_profile_m: float = 150.0,
        start_time: float = 0.0,
    ) -> None:
        super().__init__(n)
        self.grid = grid
        self.depth_profile_m = depth_profile_m
        self.start_time = start_time
        self.origin_mode = origin
        self.origin = np.zeros((n, 2))
        wet = grid.wet_mask()
        inner = np.zeros_like(wet)  # wet cells whose 3 x 3 neighbourhood is wet
        inner[1:-1, 1:-1] = True
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                inner[1:-1, 1:-1] &= wet[
                    1 + dy : wet.shape[0] - 1 + dy, 1 + dx : wet.shape[1] - 1 + dx
                ]
        self._cells = np.argwhere(inner)
        if isinstance(origin, str):
            if origin != "random":
                raise ValueError("origin must be (lat, lon) or 'random'")
            if self._cells.size == 0:
                raise ValueError("the current grid has no wet interior cell to place a mission in")
        else:
            lat0, lon0 = origin
            _, ok = sample_grid(grid, np.array([lat0]), np.array([lon0]), np.zeros(1), np.zeros(1))
            if not ok[0]:
                raise ValueError(f"origin {origin} is on land or outside {grid.source}")
            self.origin[:] = (lat0, lon0)

    def reset(self, i: int, rng: np.random.Generator, box: Box) -> None:
        if self.origin_mode == "random":
            iy, ix = self._cells[rng.integers(len(self._cells))]
            g = self.grid
            self.origin[i] = (
                g.lat[iy] + rng.uniform(-0.5, 0.5) * (g.lat[1] - g.lat[0]),
                g.lon[ix] + rng.uniform(-0.5, 0.5) * (g.lon[1] - g.lon[0]),
            )

    def sample(self, pos: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lat0 = self.origin[:, 0]
        lat = lat0 + np.degrees(pos[:, 0] / EARTH_RADIUS_M)
        lon = self.origin[:, 1] + np.degrees(
            pos[:, 1] / (EARTH_RADIUS_M * np.cos(np.radians(lat0)))
        )
        return sample_grid(
            self.grid,
            lat,
            lon,
            pos[:, 2],
            np.asarray(t) + self.start_time,
            depth_profile_m=self.depth_profile_m,
        )

    def describe(self, i: int) -> dict[str, Any]:
        return {
            "model": self.name,
            "source": self.grid.source,
            "origin_lat": float(self.origin[i, 0]),
            "origin_lon": float(self.origin[i, 1]),
        }


def scs_sample_path() -> Path:
    """Path of the committed South China Sea current sample (see its PROVENANCE.md)."""
    return Path(
        str(resources.files("auvctl.data").joinpath("currents/scs_geostrophic_20190223.nc"))
    )


@dataclass(frozen=True)
class CurrentSpec:
    """A current option by name plus its keyword arguments.

    ``name``: ``none``, ``uniform`` (``velocity=(vx, vy, vz)``), ``synthetic``
    (``config=SyntheticCurrentConfig(...)``), ``cmems-scs`` (``depth_profile_m``) or
    ``netcdf`` (``path``, ``origin`` ((lat, lon) or ``"random"``), ``time_policy``,
    ``depth_profile_m``, ``start_time``, ``lat_range``, ``lon_range``, ``min_abs_lat``
    (default 5 deg for random origins, 0 otherwise), ``sha256`` (the file must have it)).
    """

    name: str = "synthetic"
    kwargs: dict[str, Any] = field(default_factory=dict)


CURRENT_NAMES = ("none", "uniform", "synthetic", "cmems-scs", "netcdf")


def make_current(spec: CurrentSpec | str, n: int, box: Box | None = None) -> CurrentModel:
    """Build the current model for N environments from a spec or a bare name.

    For a ``netcdf`` file with a fixed origin, the grid is cropped to the mission ``box``
    around it (plus a 0.5 deg margin) unless ``lat_range``/``lon_range`` are given."""
    if isinstance(spec, str):
        spec = CurrentSpec(spec)
    kw = dict(spec.kwargs)
    if spec.name == "none":
        return UniformCurrent(n)
    if spec.name == "uniform":
        return UniformCurrent(n, **kw)
    if spec.name == "synthetic":
        return SyntheticCurrent(n, **kw)
    if spec.name == "cmems-scs":
        grid = load_current_grid(scs_sample_path(), min_abs_lat=5.0)
        model = GriddedCurrent(n, grid, origin="random", **kw)
        model.name = "cmems-scs"
        return model
    if spec.name == "netcdf":
        if "path" not in kw:
            raise ValueError("the netcdf current needs path=FILE.nc")
        want = kw.pop("sha256", None)
        if want is not None and file_sha256(kw["path"]) != want:
            raise CurrentFileError(
                f"{kw['path']} is not the file this run was made with (SHA-256 differs)"
            )
        origin = kw.get("origin", "random")
        if not isinstance(origin, str) and "lat_range" not in kw and "lon_range" not in kw:
            extent = float(np.max(np.abs(np.concatenate([(box or Box()).lo, (box or Box()).hi]))))
            dlat = math.degrees(extent / EARTH_RADIUS_M) + 0.5
            dlon = dlat / max(math.cos(math.radians(origin[0])), 1e-3)
            kw["lat_range"] = (origin[0] - dlat, origin[0] + dlat)
            kw["lon_range"] = (origin[1] - dlon, origin[1] + dlon)
        grid = load_current_grid(
            kw.pop("path"),
            time_policy=kw.pop("time_policy", "clamp"),
            lat_range=kw.pop("lat_range", None),
            lon_range=kw.pop("lon_range", None),
            # random origins keep clear of the equator, where geostrophy fails
            min_abs_lat=kw.pop("min_abs_lat", 5.0 if isinstance(origin, str) else 0.0),
        )
        return GriddedCurrent(n, grid, **kw)
    raise ValueError(f"unknown current {spec.name!r}; choose from {', '.join(CURRENT_NAMES)}")


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a current file (a run records it; a resume checks it)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
