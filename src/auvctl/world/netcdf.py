"""Gridded ocean currents from NetCDF files (CMEMS, HYCOM, CF-compliant), through xarray.

:func:`load_current_grid` finds the velocity variables by CF standard name, then by the
usual aliases, checks their units, crops to the mission area and returns a
:class:`CurrentGrid` of plain arrays.  Land and missing data stay NaN: sampling there
reports the current as *invalid*, never as zero.  Every way a file can be unusable ends
in one :class:`CurrentFileError` whose message names the problem.
"""

from __future__ import annotations

import os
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
            f"(looked for the standard_names {', '.join(STANDARD_NAMES[comp])} and the "
            f"names {', '.join(ALIASES[comp])}); variables present: "
            f"{', '.join(map(str, ds.data_vars))}"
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


MAX_SPEED_MS = 10.0  # m/s: no ocean current comes near this; larger values mean wrong units
MAX_LOAD_MB_DEFAULT = 2048  # memory one load may take (u, v, w as float64); AUVCTL_MAX_CURRENT_MB


def _axis_order(values: np.ndarray, name: str, where: str) -> np.ndarray:
    """Indices that put a coordinate axis in increasing order (any file order is accepted;
    repeated or non-finite values are refused)."""
    if values.ndim != 1:
        raise CurrentFileError(f"{where}: only 1-D {name} coordinates are supported")
    if not np.isfinite(values).all():
        raise CurrentFileError(f"{where}: the {name} axis holds NaN or inf values")
    if np.unique(values).size != values.size:
        raise CurrentFileError(
            f"{where}: the {name} axis repeats values; it cannot be interpolated"
        )
    return np.argsort(values, kind="stable")


def _within(values: np.ndarray, order: np.ndarray, rng: tuple[float, float] | None) -> np.ndarray:
    """The file indices (in increasing coordinate order) of values inside ``rng``."""
    if rng is None:
        return order
    v = values[order]
    return order[(v >= min(rng)) & (v <= max(rng))]


def _max_load_bytes() -> int:
    text = os.environ.get("AUVCTL_MAX_CURRENT_MB", str(MAX_LOAD_MB_DEFAULT))
    try:
        return int(float(text) * 2**20)
    except ValueError:
        raise CurrentFileError(f"AUVCTL_MAX_CURRENT_MB={text!r} is not a number (MB)") from None


MAX_AXIS_POINTS = 1_000_000  # points along one axis (a global 1/12 deg grid has 4320)
_LAT_UNITS = ("degrees_north", "degree_north", "degree_n", "degrees_n", "degreen", "degreesn")
_LON_UNITS = ("degrees_east", "degree_east", "degree_e", "degrees_e", "degreee", "degreese")


def _check_file(path: Path) -> None:
    """A regular file whose every declared dimension is at most MAX_AXIS_POINTS long,
    read from its header before any coordinate is (xarray loads index coordinates
    whole when it opens a file)."""
    import stat

    try:
        st = os.stat(path)
    except OSError:
        raise CurrentFileError(f"current file {path} does not exist") from None
    if not stat.S_ISREG(st.st_mode):
        raise CurrentFileError(f"current file {path} is not a regular file")
    try:
        import netCDF4

        with netCDF4.Dataset(path) as nc:
            dims = {str(k): len(v) for k, v in nc.dimensions.items()}
    except Exception:  # not a format netCDF4 reads: xarray says why below
        return
    big = {k: n for k, n in dims.items() if n > MAX_AXIS_POINTS}
    if big:
        name, n = next(iter(big.items()))
        raise CurrentFileError(
            f"{path.name}: dimension {name!r} declares {n:,} points, more than the "
            f"{MAX_AXIS_POINTS:,} an axis may have; crop the file (e.g. with ncks or cdo)"
        )


def _check_geographic(ds, dim: str, values: np.ndarray, kind: str, where: str) -> None:  # type: ignore[no-untyped-def]
    """Refuse an axis that is not latitude or longitude in degrees: values outside
    [-90, 90] (latitude) or [-360, 360] (longitude), units other than CF's degrees, or an
    ``x``/``y`` axis without degree units (a projected grid in metres)."""
    units = str(ds[dim].attrs.get("units", "")).strip()
    ok = _LAT_UNITS if kind == "latitude" else _LON_UNITS
    projected = dim in ("x", "y") and units.lower() not in ok
    if (units and units.lower() not in (*ok, "degrees", "degree")) or projected:
        raise CurrentFileError(
            f"{where}: the {kind} axis {dim!r} has units {units or '(none)'!r}, not "
            f"{ok[0]} (a projected grid in metres?); convert it to latitude/longitude degrees"
        )
    top = 90.0 if kind == "latitude" else 360.0
    if values.size and (values.min() < -top or values.max() > top):
        raise CurrentFileError(
            f"{where}: {kind} values {values.min():g}..{values.max():g} lie outside "
            f"[-{top:g}, {top:g}] deg; the axis is not in degrees"
        )


def _seconds(tv: np.ndarray, where: str) -> np.ndarray:
    """Time values as seconds since the earliest: datetime64, cftime dates (any CF
    calendar, 360_day included) or plain numbers."""
    if np.issubdtype(tv.dtype, np.datetime64):
        return ((tv - tv.min()) / np.timedelta64(1, "s")).astype(float)
    if tv.dtype == object:
        try:
            t0 = min(tv)
            return np.array([(t - t0).total_seconds() for t in tv], dtype=float)
        except (TypeError, AttributeError, ValueError):
            raise CurrentFileError(
                f"{where}: the time axis holds values that are not dates"
            ) from None
    time = np.asarray(tv, dtype=float)
    return time - time.min() if time.size else time


def load_current_grid(
    path: str | Path,
    *,
    lat_range: tuple[float, float] | None = None,
    lon_range: tuple[float, float] | None = None,
    time_policy: str = "clamp",
    min_abs_lat: float = 0.0,
) -> CurrentGrid:
    """Read a NetCDF current file, cropped to ``lat_range`` x ``lon_range`` (deg).

    Axes may come in any order (they are sorted); only the cropped part is read from disk,
    and a crop larger than ``AUVCTL_MAX_CURRENT_MB`` (default 2048) is refused.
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
    _check_file(path)
    try:
        ds = xr.open_dataset(path, decode_times=True)
    except Exception as exc:  # xarray raises many types for unreadable files
        raise CurrentFileError(
            f"cannot read {path} as NetCDF ({type(exc).__name__}: {exc})"
        ) from None
    with ds:
        return _read_grid(ds, path, lat_range, lon_range, time_policy, min_abs_lat)


def _read_grid(ds, path, lat_range, lon_range, time_policy, min_abs_lat):  # type: ignore[no-untyped-def]
    where = path.name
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
    try:
        lat = np.asarray(ds[lat_d].values, dtype=float)
        lon = np.asarray(ds[lon_d].values, dtype=float)
    except (TypeError, ValueError):
        raise CurrentFileError(f"{where}: the latitude or longitude axis is not numeric") from None
    _check_geographic(ds, lat_d, lat[np.isfinite(lat)], "latitude", where)
    _check_geographic(ds, lon_d, lon[np.isfinite(lon)], "longitude", where)
    depth = np.abs(np.asarray(ds[dep_d].values, dtype=float)) if dep_d else np.zeros(1)
    if tim_d is not None:
        time = _seconds(ds[tim_d].values, where)
    else:
        time = np.zeros(1)
    if lon_range is not None and lon.size and lon.max() > 180.0 and min(lon_range) < 0:
        lon_range = (lon_range[0] % 360.0, lon_range[1] % 360.0)
    sel = {
        lat_d: _within(lat, _axis_order(lat, "latitude", where), lat_range),
        lon_d: _within(lon, _axis_order(lon, "longitude", where), lon_range),
    }
    if sel[lat_d].size == 0 or sel[lon_d].size == 0:
        la, lo = lat_range or (-90.0, 90.0), lon_range or (-360.0, 360.0)
        raise CurrentFileError(
            f"{where} does not overlap the mission area lat {la}, lon {lo} "
            f"(file covers lat {lat.min():.3f}..{lat.max():.3f}, "
            f"lon {lon.min():.3f}..{lon.max():.3f})"
        )
    if sel[lat_d].size < 2 or sel[lon_d].size < 2:
        raise CurrentFileError(
            f"{where}: the mission area covers {sel[lat_d].size} latitude(s) x "
            f"{sel[lon_d].size} longitude(s); interpolation needs at least 2 x 2 grid points "
            "(widen lat_range / lon_range)"
        )
    if dep_d is not None:
        sel[dep_d] = _axis_order(depth, "depth", where)
    if tim_d is not None:
        sel[tim_d] = _axis_order(time, "time", where)
    cells = int(np.prod([len(v) for v in sel.values()]))
    need = cells * 8 * 3
    if need > _max_load_bytes():
        raise CurrentFileError(
            f"{where}: the mission area holds {cells:,} cells ({need / 2**30:.1f} GiB as float64), "
            f"more than the {_max_load_bytes() / 2**30:.1f} GiB a load may take; crop it with "
            "lat_range / lon_range, or raise AUVCTL_MAX_CURRENT_MB"
        )

    def arr(name):  # type: ignore[no-untyped-def]
        var = ds[name]
        if set(var.dims) != set(u.dims):
            raise CurrentFileError(f"variables {un!r} and {name!r} are on different grids")
        a = var.isel(sel).transpose(*dims).values.astype(float) * _scale(var)
        if tim_d is None:
            a = a[None]
        if dep_d is None:
            a = a[:, None]
        return a

    U, V = arr(un), arr(vn)
    W = arr(wn) if wn is not None else np.zeros_like(U)
    lat, lon = lat[sel[lat_d]], lon[sel[lon_d]]
    if dep_d is not None:
        depth = depth[sel[dep_d]]
    if tim_d is not None:
        time = time[sel[tim_d]]
    for comp, a in (("u", U), ("v", V), ("w", W)):
        top = np.nanmax(np.abs(a)) if np.isfinite(a).any() else 0.0
        if top > MAX_SPEED_MS:
            raise CurrentFileError(
                f"{where}: {comp} reaches {top:.3g} m/s after its units; ocean currents stay "
                f"below about 3 m/s (limit {MAX_SPEED_MS:g} m/s): check the units attribute"
            )
    if min_abs_lat > 0:
        near = np.abs(lat) < min_abs_lat
        U[:, :, near], V[:, :, near], W[:, :, near] = np.nan, np.nan, np.nan
    if not (np.isfinite(U) & np.isfinite(V)).any():
        raise CurrentFileError(f"{where}: every cell in the mission area is NaN (land or no data)")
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
