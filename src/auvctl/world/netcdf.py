"""Gridded ocean currents from NetCDF files (CMEMS, HYCOM, CF-compliant), through xarray.

:func:`load_current_grid` finds the velocity variables by CF standard name, then by the
usual aliases, checks their units, crops to the mission area and returns a
:class:`CurrentGrid` of plain arrays.  Land and missing data stay NaN: sampling there
reports the current as *invalid*, never as zero.  Every way a file can be unusable ends
in one :class:`CurrentFileError` whose message names the problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvctl.numerics import exp

EARTH_RADIUS_M = 6_371_000.0  # mean Earth radius (IUGG)

#: CF standard names, then aliases, for each component
STANDARD_NAMES: dict[str, tuple[str, ...]] = {
    "u": (
        "eastward_sea_water_velocity",
        "surface_geostrophic_eastward_sea_water_velocity",
        "surface_geostrophic_eastward_sea_water_velocity_assuming_sea_level_for_geoid",
        "baroclinic_eastward_sea_water_velocity",
    ),
    "v": (
        "northward_sea_water_velocity",
        "surface_geostrophic_northward_sea_water_velocity",
        "surface_geostrophic_northward_sea_water_velocity_assuming_sea_level_for_geoid",
        "baroclinic_northward_sea_water_velocity",
    ),
    "w": ("upward_sea_water_velocity",),
}
ALIASES: dict[str, tuple[str, ...]] = {
    "u": ("uo", "water_u", "ugos", "u", "uvel", "U"),
    "v": ("vo", "water_v", "vgos", "v", "vvel", "V"),
    "w": ("wo", "water_w", "w", "wvel", "W"),
}
COORDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # (standard names, names)
    "lat": (("latitude",), ("latitude", "lat", "nav_lat", "y")),
    "lon": (("longitude",), ("longitude", "lon", "nav_lon", "x")),
    "depth": (("depth",), ("depth", "z", "lev", "deptht", "depthu")),
    "time": (("time",), ("time", "t", "MT")),
}
_UNITS = {
    "m/s": 1.0,
    "m s-1": 1.0,
    "m s**-1": 1.0,
    "m.s-1": 1.0,
    "meter/second": 1.0,
    "meters/second": 1.0,
    "metre/second": 1.0,
    "m sec-1": 1.0,
    "meter second-1": 1.0,
    "cm/s": 0.01,
    "cm s-1": 0.01,
    "cm.s-1": 0.01,
}
TIME_POLICIES = ("clamp", "periodic", "error")


class CurrentFileError(ValueError):
    """A current file the loader cannot use; the message names what is wrong."""


@dataclass(frozen=True)
class CurrentGrid:
    """Currents on a lat/lon(/depth)(/time) grid, NaN where there is land or no data.

    ``u``, ``v``, ``w`` (m/s, east, north, up as in the file) have shape (nt, nz, nlat, nlon);
    ``lat``, ``lon`` (deg, increasing), ``depth`` (m, positive down, increasing; one level
    0 for surface fields), ``time`` (s since the first record).
    """

    lat: np.ndarray
    lon: np.ndarray
    depth: np.ndarray
    time: np.ndarray
    u: np.ndarray
    v: np.ndarray
    w: np.ndarray
    source: str
    time_policy: str = "clamp"

    @property
    def surface_only(self) -> bool:
        return self.depth.size == 1

    def wet_mask(self) -> np.ndarray:
        """(nlat, nlon) True where the first record's top level has finite u and v."""
        return np.isfinite(self.u[0, 0]) & np.isfinite(self.v[0, 0])


def _find_var(ds, comp: str, required: bool):  # type: ignore[no-untyped-def]
    for std in STANDARD_NAMES[comp]:
        for name, var in ds.data_vars.items():
            if var.attrs.get("standard_name") == std:
                return name
    for alias in ALIASES[comp]:
        if alias in ds.data_vars:
            return alias
    if required:
        raise CurrentFileError(
            f"no {'eastward' if comp == 'u' else 'northward'} velocity variable found "
            f"(looked for standard_name {STANDARD_NAMES[comp][0]!r} and names "
            f"{', '.join(ALIASES[comp])}); variables present: {', '.join(map(str, ds.data_vars))}"
        )
    return None


def _find_coord(ds, var, kind: str, required: bool):  # type: ignore[no-untyped-def]
    stds, names = COORDS[kind]
    for dim in var.dims:
        c = ds[dim] if dim in ds.variables else None
        if c is not None and (c.attrs.get("standard_name") in stds or dim in names):
            return dim
        if kind == "time" and c is not None and np.issubdtype(c.dtype, np.datetime64):
            return dim
    if required:
        raise CurrentFileError(
            f"the velocity variable {var.name!r} has no {kind} dimension "
            f"(dimensions: {', '.join(map(str, var.dims))})"
        )
    return None


def _scale(var) -> float:  # type: ignore[no-untyped-def]
    units = str(var.attrs.get("units", "")).strip()
    if units not in _UNITS:
        raise CurrentFileError(
            f"variable {var.name!r} has units {units!r}; expected a velocity "
            f"such as 'm/s', 'm s-1' or 'cm/s'"
        )
    return _UNITS[units]


def load_current_grid(
    path: str | Path,
    *,
    lat_range: tuple[float, float] | None = None,
    lon_range: tuple[float, float] | None = None,
    time_policy: str = "clamp",
    min_abs_lat: float = 0.0,
) -> CurrentGrid:
    """Read a NetCDF current file and crop it to ``lat_range`` x ``lon_range`` (deg).

    ``time_policy`` says what sampling outside the file's time span does: ``clamp`` (hold
    the first/last record), ``periodic`` (wrap around) or ``error``.  ``min_abs_lat``
    masks cells closer to the equator (surface geostrophic currents are undefined there).
    """
    import xarray as xr

    if time_policy not in TIME_POLICIES:
        raise CurrentFileError(
            f"time policy {time_policy!r} unknown; use {', '.join(TIME_POLICIES)}"
        )
    path = Path(path)
    if not path.is_file():
        raise CurrentFileError(f"current file {path} does not exist")
    try:
        ds = xr.open_dataset(path, decode_times=True)
    except Exception as exc:  # xarray raises many types for unreadable files
        raise CurrentFileError(
            f"cannot read {path} as NetCDF ({type(exc).__name__}: {exc})"
        ) from None
    with ds:
        un, vn = _find_var(ds, "u", True), _find_var(ds, "v", True)
        wn = _find_var(ds, "w", False)
        u = ds[un]
        lat_d = _find_coord(ds, u, "lat", True)
        lon_d = _find_coord(ds, u, "lon", True)
        dep_d = _find_coord(ds, u, "depth", False)
        tim_d = _find_coord(ds, u, "time", False)
        dims = [d for d in (tim_d, dep_d, lat_d, lon_d) if d is not None]
        extra = [d for d in u.dims if d not in dims]
        if extra:
            raise CurrentFileError(f"variable {un!r} has unexpected dimensions {extra}")
        lat = np.asarray(ds[lat_d].values, dtype=float)
        lon = np.asarray(ds[lon_d].values, dtype=float)
        if lat.ndim != 1 or lon.ndim != 1:
            raise CurrentFileError("only regular lat/lon grids (1-D coordinates) are supported")

        def arr(name):  # type: ignore[no-untyped-def]
            var = ds[name]
            if set(var.dims) != set(u.dims):
                raise CurrentFileError(f"variables {un!r} and {name!r} are on different grids")
            a = var.transpose(*dims).values.astype(float) * _scale(var)
            if tim_d is None:
                a = a[None]
            if dep_d is None:
                a = a[:, None]
            return a

        U, V = arr(un), arr(vn)
        W = arr(wn) if wn is not None else np.zeros_like(U)
        if dep_d is not None:
            depth = np.abs(np.asarray(ds[dep_d].values, dtype=float))
        else:
            depth = np.zeros(1)
        if tim_d is not None:
            tv = ds[tim_d].values
            if np.issubdtype(tv.dtype, np.datetime64):
                time = (tv - tv[0]) / np.timedelta64(1, "s")
            else:
                time = np.asarray(tv, dtype=float) - float(tv[0])
            time = np.asarray(time, dtype=float)
        else:
            time = np.zeros(1)

    # normalise orientation: increasing lat, lon, depth, time
    if lat.size > 1 and lat[0] > lat[-1]:
        lat, U, V, W = lat[::-1], U[:, :, ::-1], V[:, :, ::-1], W[:, :, ::-1]
    if depth.size > 1 and depth[0] > depth[-1]:
        depth, U, V, W = depth[::-1], U[:, ::-1], V[:, ::-1], W[:, ::-1]
    if lon_range is not None and lon.max() > 180.0 and min(lon_range) < 0:
        lon_range = (lon_range[0] % 360.0, lon_range[1] % 360.0)
    # crop
    if lat_range is not None or lon_range is not None:
        la = lat_range or (-90.0, 90.0)
        lo = lon_range or (-360.0, 360.0)
        mi = (lat >= min(la)) & (lat <= max(la))
        mj = (lon >= min(lo)) & (lon <= max(lo))
        if not mi.any() or not mj.any():
            raise CurrentFileError(
                f"{path.name} does not overlap the mission area lat {la}, lon {lo} "
                f"(file covers lat {lat.min():.3f}..{lat.max():.3f}, "
                f"lon {lon.min():.3f}..{lon.max():.3f})"
            )
        lat, lon = lat[mi], lon[mj]
        U, V, W = (a[:, :, mi][:, :, :, mj] for a in (U, V, W))
    if min_abs_lat > 0:
        near = np.abs(lat) < min_abs_lat
        U[:, :, near], V[:, :, near], W[:, :, near] = np.nan, np.nan, np.nan
    if not (np.isfinite(U) & np.isfinite(V)).any():
        raise CurrentFileError(
            f"{path.name}: every cell in the mission area is NaN (land or no data)"
        )
    W = np.where(np.isfinite(U) & np.isfinite(V) & ~np.isfinite(W), 0.0, W)  # w absent -> 0
    return CurrentGrid(
        lat=lat,
        lon=lon,
        depth=depth,
        time=time,
        u=U,
        v=V,
        w=W,
        source=str(path),
        time_policy=time_policy,
    )


def _bracket(axis: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower index, upper index and weight of ``q`` on an increasing axis; outside -> -1."""
    n = axis.size
    if n == 1:  # a single level or record holds everywhere
        z = np.zeros(q.shape, dtype=int)
        return z, z, np.zeros(q.shape)
    i = np.clip(np.searchsorted(axis, q, side="right") - 1, 0, n - 2)
    w = (q - axis[i]) / (axis[i + 1] - axis[i])
    out = (q < axis[0]) | (q > axis[-1])
    return np.where(out, -1, i), i + 1, np.clip(w, 0.0, 1.0)


def sample_grid(
    grid: CurrentGrid,
    lat: np.ndarray,
    lon: np.ndarray,
    depth: np.ndarray,
    t: np.ndarray,
    depth_profile_m: float = 150.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Current (n, 3) NED (m/s) and validity (n,) at points given in degrees, m and s.

    Linear interpolation in every axis; a point outside the grid or next to a NaN cell is
    invalid (velocity 0, flag False).  Surface-only grids extend to depth as
    ``u(z) = u_surface exp(-z / depth_profile_m)``; 3-D grids hold the top level above
    their first depth and are invalid below their last.
    """
    lat, lon, depth, t = (np.asarray(a, dtype=float) for a in (lat, lon, depth, t))
    if grid.lon.max() > 180.0:
        lon = np.mod(lon, 360.0)
    tt = t.copy()
    if grid.time.size > 1:
        t0, t1 = grid.time[0], grid.time[-1]
        if grid.time_policy == "clamp":
            tt = np.clip(tt, t0, t1)
        elif grid.time_policy == "periodic":
            tt = t0 + np.mod(tt - t0, t1 - t0)
        elif np.any((tt < t0) | (tt > t1)):
            raise CurrentFileError(
                f"time {tt.max():.0f} s is outside the current file's span "
                f"({t0:.0f}..{t1:.0f} s) and the time policy is 'error'"
            )
    else:
        tt = np.zeros_like(tt)
    if grid.surface_only:
        dd = np.zeros_like(depth)
    else:
        dd = np.maximum(depth, grid.depth[0])
    it0, it1, wt = _bracket(grid.time, tt)
    iz0, iz1, wz = _bracket(grid.depth, dd)
    iy0, iy1, wy = _bracket(grid.lat, lat)
    ix0, ix1, wx = _bracket(grid.lon, lon)
    valid = (it0 >= 0) & (iz0 >= 0) & (iy0 >= 0) & (ix0 >= 0)
    it0, iz0, iy0, ix0 = (np.maximum(a, 0) for a in (it0, iz0, iy0, ix0))
    # corners: only along axes with more than one entry
    t_c = [(it0, 1 - wt), (it1, wt)] if grid.time.size > 1 else [(it0, 1.0)]
    z_c = [(iz0, 1 - wz), (iz1, wz)] if grid.depth.size > 1 else [(iz0, 1.0)]
    corners = []
    for a_t, w_t in t_c:
        for a_z, w_z in z_c:
            for a_y, w_y in ((iy0, 1 - wy), (iy1, wy)):
                for a_x, w_x in ((ix0, 1 - wx), (ix1, wx)):
                    corners.append(((a_t, a_z, a_y, a_x), w_t * w_z * w_y * w_x))
    out = np.zeros((lat.size, 3))
    for comp, arr in enumerate((grid.v, grid.u, grid.w)):  # NED order: north, east, up
        acc = np.zeros(lat.size)
        for idx, wgt in corners:
            acc += wgt * arr[idx]
        out[:, comp] = acc
    out[:, 2] = -out[:, 2]  # up -> down
    valid &= np.isfinite(out).all(axis=1)
    if grid.surface_only:
        out *= exp(-np.maximum(depth, 0.0) / depth_profile_m)[:, None]
    out[~valid] = 0.0
    return out, valid
