import numpy as np
import pytest
import xarray as xr

from auvctl.world import (
    CurrentFileError,
    CurrentSpec,
    GriddedCurrent,
    load_current_grid,
    make_current,
)
from auvctl.world.currents import scs_sample_path
from auvctl.world.geometry import Box
from auvctl.world.netcdf import sample_grid


def _write(path, **kw):
    lat = np.linspace(30.0, 31.0, 5)
    lon = np.linspace(-70.0, -69.0, 6)
    t = np.array(["2020-01-01T00", "2020-01-01T06"], dtype="datetime64[ns]")
    depth = np.array([0.0, 10.0, 50.0])
    shape = (2, 3, 5, 6)
    u = np.full(shape, 0.3)
    u[1] = 0.5  # second record faster
    v = np.full(shape, -0.1)
    names = kw.pop("names", ("uo", "vo"))
    units = kw.pop("units", "m s-1")
    attrs_u = {"units": units, "standard_name": "eastward_sea_water_velocity"}
    attrs_v = {"units": units, "standard_name": "northward_sea_water_velocity"}
    if kw.pop("land", False):
        u[:, :, 2, 3] = np.nan
        v[:, :, 2, 3] = np.nan
    if kw.pop("all_nan", False):
        u[:] = np.nan
    ds = xr.Dataset(
        {
            names[0]: (("time", "depth", "latitude", "longitude"), u, attrs_u),
            names[1]: (("time", "depth", "latitude", "longitude"), v, attrs_v),
        },
        coords={"time": t, "depth": depth, "latitude": lat, "longitude": lon},
    )
    ds.to_netcdf(path)
    return path


def test_committed_crop_loads_and_samples():
    g = load_current_grid(scs_sample_path(), min_abs_lat=5.0)
    assert g.surface_only and g.u.shape == (1, 1, 72, 64)
    wet = g.wet_mask()
    assert 0.5 < wet.mean() < 0.95  # South China Sea with its coasts and islands
    sp = np.hypot(g.u[0, 0][wet], g.v[0, 0][wet])
    assert 0.0 < np.median(sp) < 0.5 and sp.max() < 2.0
    land = np.argwhere(~wet)[0]
    v, ok = sample_grid(
        g, np.array([g.lat[land[0]]]), np.array([g.lon[land[1]]]), np.zeros(1), np.zeros(1)
    )
    assert not ok[0] and np.all(v == 0.0)  # land: reported invalid, never a silent zero current


def test_cmems_option_places_missions_on_wet_water_with_a_depth_profile():
    c = make_current("cmems-scs", 50)
    for i in range(50):
        c.reset(i, np.random.default_rng(i), Box())
    pos = np.zeros((50, 3))
    pos[:, 2] = 0.0
    v0, ok0 = c.sample(pos, np.zeros(50))
    pos[:, 2] = 150.0
    v1, ok1 = c.sample(pos, np.zeros(50))
    assert ok0.all() and ok1.all()
    assert np.allclose(v1, v0 * np.exp(-1.0))


def test_cmems_style_file_with_depth_time_and_policies(tmp_path):
    p = _write(tmp_path / "c.nc")
    g = load_current_grid(p, time_policy="clamp")
    assert g.u.shape == (2, 3, 5, 6) and np.allclose(g.time, [0, 21600])
    lat, lon, z = np.array([30.5]), np.array([-69.5]), np.array([5.0])
    v, ok = sample_grid(g, lat, lon, z, np.array([10800.0]))
    assert ok[0] and v[0, 1] == pytest.approx(0.4) and v[0, 0] == pytest.approx(-0.1)
    v, _ = sample_grid(g, lat, lon, z, np.array([1e6]))  # clamp: hold the last record
    assert v[0, 1] == pytest.approx(0.5)
    gp = load_current_grid(p, time_policy="periodic")
    v, _ = sample_grid(gp, lat, lon, z, np.array([21600.0 + 10800.0]))
    assert v[0, 1] == pytest.approx(0.4)
    ge = load_current_grid(p, time_policy="error")
    with pytest.raises(CurrentFileError, match="outside"):
        sample_grid(ge, lat, lon, z, np.array([1e6]))
    _, ok = sample_grid(g, lat, lon, np.array([80.0]), np.zeros(1))
    assert not ok[0]  # below the deepest level


def test_hycom_aliases_and_cm_per_s(tmp_path):
    p = _write(tmp_path / "h.nc", names=("water_u", "water_v"), units="cm/s")
    ds = xr.open_dataset(p)
    for v in ("water_u", "water_v"):
        del ds[v].attrs["standard_name"]
    ds.load().to_netcdf(tmp_path / "h2.nc")
    g = load_current_grid(tmp_path / "h2.nc")
    assert np.nanmax(g.u) == pytest.approx(0.005)


def test_land_cells_are_invalid(tmp_path):
    g = load_current_grid(_write(tmp_path / "l.nc", land=True))
    _, ok = sample_grid(g, np.array([g.lat[2]]), np.array([g.lon[3]]), np.zeros(1), np.zeros(1))
    assert not ok[0]


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("missing", "no eastward velocity"),
        ("units", "units 'knots'"),
        ("all_nan", "every cell"),
        ("no_overlap", "does not overlap"),
        ("absent", "does not exist"),
        ("not_netcdf", "cannot read"),
    ],
)
def test_unusable_files_give_one_clear_error(tmp_path, kind, message):
    kwargs = {}
    p = tmp_path / "bad.nc"
    if kind == "missing":
        xr.Dataset(
            {"temp": (("latitude",), np.zeros(3))}, coords={"latitude": [0.0, 1.0, 2.0]}
        ).to_netcdf(p)
    elif kind == "units":
        _write(p, units="knots")
    elif kind == "all_nan":
        _write(p, all_nan=True)
    elif kind == "no_overlap":
        _write(p)
        kwargs = {"lat_range": (10.0, 11.0), "lon_range": (100.0, 101.0)}
    elif kind == "absent":
        p = tmp_path / "nothing.nc"
    else:
        p.write_text("this is not a NetCDF file\n")
    with pytest.raises(CurrentFileError, match=message):
        load_current_grid(p, **kwargs)


def test_netcdf_current_option(tmp_path):
    p = _write(tmp_path / "c.nc")
    c = make_current(CurrentSpec("netcdf", {"path": str(p), "origin": (30.5, -69.5)}), 2)
    assert isinstance(c, GriddedCurrent)
    assert c.grid.lat.min() >= 30.0 - 1e-9 and c.grid.lon.size == 6  # cropped around the box
    v, ok = c.sample(np.array([[0.0, 0.0, 5.0], [100.0, -50.0, 5.0]]), np.zeros(2))
    assert ok.all() and np.allclose(v[:, 1], 0.3)


def _field(path, lat, lon, u_of=lambda la, lo: 0.1 * la + 0.01 * lo, scale=1.0):
    """A surface current whose value identifies its grid point: u = 0.1 lat + 0.01 lon."""
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    u = u_of(la, lo) * scale
    attrs = {"units": "m/s"}
    xr.Dataset(
        {"uo": (("latitude", "longitude"), u, attrs), "vo": (("latitude", "longitude"),
                                                             np.zeros_like(u), attrs)},
        coords={"latitude": lat, "longitude": lon},
    ).to_netcdf(path)  # fmt: skip
    return path


def test_axes_in_any_order_give_the_same_grid(tmp_path):
    lat, lon = np.linspace(20.0, 21.0, 6), np.linspace(110.0, 111.0, 5)
    ref = load_current_grid(_field(tmp_path / "a.nc", lat, lon))
    rng = np.random.default_rng(0)
    for name, la, lo in [
        ("desc_lon.nc", lat, lon[::-1]),
        ("desc_lat.nc", lat[::-1], lon),
        ("shuffled.nc", rng.permutation(lat), rng.permutation(lon)),
    ]:
        g = load_current_grid(_field(tmp_path / name, la, lo))
        assert np.array_equal(g.lat, ref.lat) and np.array_equal(g.lon, ref.lon), name
        np.testing.assert_allclose(g.u, ref.u, rtol=0, atol=1e-12, err_msg=name)


def test_a_repeated_axis_value_is_refused(tmp_path):
    lat = np.array([20.0, 20.5, 20.5, 21.0])
    with pytest.raises(CurrentFileError, match="latitude axis repeats values"):
        load_current_grid(_field(tmp_path / "r.nc", lat, np.linspace(110.0, 111.0, 4)))


def test_a_single_row_grid_is_refused(tmp_path):
    p = _field(tmp_path / "s.nc", np.array([20.0]), np.linspace(110.0, 111.0, 4))
    with pytest.raises(CurrentFileError, match="1 latitude"):
        load_current_grid(p)


def test_implausible_speeds_are_refused(tmp_path):
    p = _field(tmp_path / "f.nc", np.linspace(20.0, 21.0, 3), np.linspace(110.0, 111.0, 3),
               u_of=lambda la, lo: np.full(la.shape, 1e6))  # fmt: skip
    with pytest.raises(CurrentFileError, match="check the units"):
        load_current_grid(p)


def test_a_huge_declared_grid_is_cropped_lazily_or_refused(tmp_path):
    import netCDF4

    p = tmp_path / "huge.nc"
    with netCDF4.Dataset(p, "w") as ds:
        ds.createDimension("latitude", 20000)
        ds.createDimension("longitude", 20000)
        ds.createVariable("latitude", "f8", ("latitude",))[:] = np.linspace(-60, 60, 20000)
        ds.createVariable("longitude", "f8", ("longitude",))[:] = np.linspace(0, 359.9, 20000)
        for name in ("uo", "vo"):
            v = ds.createVariable(name, "f4", ("latitude", "longitude"), zlib=True,
                                  chunksizes=(500, 500))  # fmt: skip
            v.units = "m/s"
            v[13300:13400, 6100:6150] = 0.1  # the only data written: the mission area
    assert p.stat().st_size < 5_000_000  # a small file that declares 400 million cells
    with pytest.raises(CurrentFileError, match="more than the"):
        load_current_grid(p)
    g = load_current_grid(p, lat_range=(20.0, 20.1), lon_range=(110.0, 110.1))
    assert g.u.shape[2:] == (17, 6) and np.allclose(g.u, 0.1)


def test_compare_runs_in_a_users_current_file(tmp_path):
    import json

    from conftest import assert_user_error

    from auvctl.cli import main
    from auvctl.world.currents import scs_sample_path

    f = tmp_path / "mine.nc"
    f.write_bytes(scs_sample_path().read_bytes())
    out = tmp_path / "o"
    base = ["compare", "--workers", "1", "--methods", "apf", "--scenarios", "static", "--runs", "2",
            "--trajectories", "0", "--no-progress"]  # fmt: skip
    assert main([*base, "--current", str(f), "--out", str(out)]) == 0
    meta = json.loads((out / "run.json").read_text())
    cur = meta["scenarios"]["static"]["current"]
    assert cur["name"] == "netcdf" and cur["kwargs"]["sha256"] and "mine.nc" in meta["condition"]
    assert_user_error([*base, "--current", str(tmp_path / "none.nc"), "--out", str(tmp_path / "a")],
                      tmp_path, match="no such file")  # fmt: skip
    assert_user_error([*base, "--current", str(f), "--current-origin", "north", "--out",
                       str(tmp_path / "b")], tmp_path, match="LAT,LON")  # fmt: skip
    assert_user_error([*base, "--current", str(f), "--condition", "cmems-scs", "--out",
                       str(tmp_path / "c")], tmp_path, match="both set the current")  # fmt: skip
    f.write_bytes(f.read_bytes() + b"\\0")  # the file changed since: a resume refuses it
    assert_user_error([*base, "--current", str(f), "--out", str(out)], tmp_path)


def test_the_origin_is_in_info_and_random_origins_avoid_the_equator():
    from auvctl.env import make_config
    from auvctl.env.engine import AUVAvoidCore
    from auvctl.world.currents import CurrentSpec, scs_sample_path

    spec = CurrentSpec("netcdf", {"path": str(scs_sample_path()), "origin": "random"})
    core = AUVAvoidCore(make_config("static", current=spec), n=1)
    for seed in range(10):
        core.reset_env(0, seed)
        core.refresh()
        lat, _ = core.info(0)["origin"]
        assert abs(lat) >= 5.0
    info = AUVAvoidCore(make_config("static"), n=1).info(0)
    assert info["origin_valid"] is False and info["origin"].tolist() == [0.0, 0.0]
