"""NetCDF currents with impossible coordinates, huge declared axes, other calendars or no
file behind the name: one CurrentFileError line each, before anything large is read."""

import os
import time

import numpy as np
import pytest
import xarray as xr

from auvctl.world.netcdf import CurrentFileError, load_current_grid


def _grid(path, lat, lon, lat_name="latitude", lon_name="longitude", lat_attrs=None,
          lon_attrs=None, time=None):  # fmt: skip
    shape = (len(lat), len(lon))
    dims: tuple[str, ...] = (lat_name, lon_name)
    coords = {
        lat_name: (lat_name, lat, lat_attrs or {}),
        lon_name: (lon_name, lon, lon_attrs or {}),
    }
    if time is not None:
        dims, shape = ("time", *dims), (len(time), *shape)
        coords["time"] = time
    u = np.full(shape, 0.1)
    ds = xr.Dataset(
        {"uo": (dims, u, {"units": "m/s"}), "vo": (dims, u.copy(), {"units": "m/s"})},
        coords=coords,
    )
    ds.to_netcdf(path)
    return path


LAT, LON = np.linspace(20.0, 21.0, 5), np.linspace(110.0, 111.0, 5)


def test_latitudes_beyond_the_pole_are_refused(tmp_path):
    p = _grid(tmp_path / "a.nc", np.linspace(100.0, 120.0, 5), LON)
    with pytest.raises(CurrentFileError, match=r"latitude values 100\.\.120 lie outside"):
        load_current_grid(p)


@pytest.mark.parametrize("units", [{"units": "m"}, {}])
def test_projected_x_y_axes_are_refused(tmp_path, units):
    p = _grid(tmp_path / "xy.nc", np.linspace(0.0, 2000.0, 5), np.linspace(0.0, 2000.0, 5),
              lat_name="y", lon_name="x", lat_attrs=units, lon_attrs=units)  # fmt: skip
    with pytest.raises(CurrentFileError, match="a projected grid in metres"):
        load_current_grid(p)


def test_wrong_degree_units_are_refused_and_cf_units_accepted(tmp_path):
    p = _grid(tmp_path / "m.nc", LAT, LON, lat_attrs={"units": "m"})
    with pytest.raises(CurrentFileError, match="has units 'm', not degrees_north"):
        load_current_grid(p)
    p = _grid(tmp_path / "ok.nc", LAT, LON, lat_attrs={"units": "degrees_north"},
              lon_attrs={"units": "degrees_east"})  # fmt: skip
    assert load_current_grid(p).lat.size == 5


def test_a_360_day_calendar_is_read(tmp_path):
    t = xr.DataArray([0.0, 1.0, 2.0], dims="time",
                     attrs={"units": "days since 2000-01-01", "calendar": "360_day"})  # fmt: skip
    p = tmp_path / "c.nc"
    _grid(p, LAT, LON, time=t)
    g = load_current_grid(p)
    assert np.allclose(g.time, [0.0, 86400.0, 172800.0])


def test_a_huge_declared_axis_is_refused_before_it_is_read(tmp_path):
    import netCDF4

    p = tmp_path / "huge.nc"
    with netCDF4.Dataset(p, "w") as nc:
        nc.createDimension("latitude", 100_000_000)
        nc.createDimension("longitude", 2)
        nc.createVariable("latitude", "f8", ("latitude",))
        nc.createVariable("longitude", "f8", ("longitude",))[:] = [0.0, 1.0]
        for name in ("uo", "vo"):
            v = nc.createVariable(name, "f4", ("latitude", "longitude"))
            v.units = "m/s"
    assert p.stat().st_size < 1_000_000
    t0 = time.monotonic()
    with pytest.raises(CurrentFileError, match="declares 100,000,000 points"):
        load_current_grid(p)
    assert time.monotonic() - t0 < 5.0


def test_a_fifo_is_not_a_current_file(tmp_path):
    os.mkfifo(tmp_path / "f.nc")
    with pytest.raises(CurrentFileError, match="is not a regular file"):
        load_current_grid(tmp_path / "f.nc")
