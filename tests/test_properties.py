"""Property-based checks of the input boundaries (hypothesis): each input gives one clean
line (a UserError, ValueError or the module's own error, with no newline) or a valid
result, never another exception, a hang or a silent change."""

import argparse
import math

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from auvctl.errors import UserError

FAST = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
FEW = settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.booleans(),
    st.none(),
    st.text(max_size=5),
)


def _one_line(exc: BaseException) -> None:
    assert "\n" not in str(exc) and str(exc).strip(), repr(exc)


@FAST
@given(st.text(max_size=40))
def test_method_names_resolve_or_are_refused(name):
    from auvctl.evaluation.episodes import METHOD_NAME
    from auvctl.evaluation.registry import resolve

    try:
        spec = resolve(name)
    except ValueError as exc:
        _one_line(exc)
        return
    assert METHOD_NAME.fullmatch(spec.name)


@FAST
@given(st.lists(st.text(max_size=30), max_size=4))
def test_method_options_parse_or_are_refused(items):
    from auvctl.evaluation.cli import method_options

    try:
        out = method_options(items, ["apf", "rmpc"])
    except UserError as exc:
        _one_line(exc)
        return
    assert set(out) <= {"apf", "rmpc"}


@FAST
@given(st.text(max_size=12))
def test_whole_number_options_parse_or_are_refused(text):
    from auvctl.evaluation.cli import _positive_int

    try:
        v = _positive_int(text)
    except argparse.ArgumentTypeError as exc:
        _one_line(exc)
        return
    assert isinstance(v, int) and v >= 0


@FAST
@given(st.integers(-5, 10**6), st.integers(-5, 10**7), st.integers(-5, 10**4), st.text(max_size=4))
def test_compare_settings_are_checked(runs, workers, traj, out):
    from auvctl.evaluation.compare import CompareSettings, _check_settings

    s = CompareSettings(["static"], ["apf"], runs=runs, workers=workers, trajectory_runs=traj,
                        out=out or ".")  # fmt: skip
    try:
        _check_settings(s)
    except UserError as exc:
        _one_line(exc)
        return
    assert 1 <= runs <= 10_000 and 0 <= workers <= 512 and traj >= 0


_ENV_KEYS = {
    "observation": ("k_nearest", "clip", "risk_in_obs", "bogus"),
    "reward": ("lambda_1", "r_goal", "cost_margin", "bogus"),
    "risk_config": ("dcpa_range", "tcpa_scale", "cti", "bogus"),
}


@st.composite
def policy_envs(draw):
    env = {}
    for section, keys in _ENV_KEYS.items():
        if draw(st.booleans()):
            env[section] = draw(st.dictionaries(st.sampled_from(keys), numbers, max_size=3))
    if draw(st.booleans()):
        env["risk"] = draw(st.sampled_from(["cti", "dcpa", "tcpa", "distance", "nope", 3]))
    if draw(st.booleans()):
        env[draw(st.sampled_from(["scenario", "time_limit", "obstacles"]))] = 1
    return env


@FAST
@given(policy_envs())
def test_policy_sidecar_settings_are_usable_or_refused(env):
    from auvctl.training.checkpoint import CheckpointError
    from auvctl.training.validate import policy_env, policy_observation_size

    try:
        size = policy_observation_size(policy_env(env, "p.json"), "p.json")
    except CheckpointError as exc:
        _one_line(exc)
        return
    assert isinstance(size, int) and size > 0
    from auvctl.env.config import make_config

    cfg = make_config(**env)  # accepted: every number in it is usable
    assert math.isfinite(cfg.observation.clip) and cfg.observation.clip > 0
    assert all(math.isfinite(v) for v in vars(cfg.reward).values())


coords = st.lists(
    st.one_of(st.floats(min_value=-1e4, max_value=1e4), st.sampled_from([math.nan, math.inf])),
    min_size=1, max_size=6,
)  # fmt: skip
units = st.sampled_from([None, "degrees_north", "degrees_east", "degrees", "m", "km", "", "deg"])


@FEW
@given(coords, coords, units, units, st.sampled_from([("latitude", "longitude"), ("y", "x")]))
def test_netcdf_coordinates_load_or_are_refused(tmp_path_factory, lat, lon, ulat, ulon, names):
    from auvctl.world.netcdf import CurrentFileError, load_current_grid

    p = tmp_path_factory.mktemp("nc") / "c.nc"
    la, lo = names
    u = np.full((len(lat), len(lon)), 0.2)
    ds = xr.Dataset(
        {"uo": ((la, lo), u, {"units": "m/s"}), "vo": ((la, lo), u.copy(), {"units": "m/s"})},
        coords={la: (la, lat, {"units": ulat} if ulat is not None else {}),
                lo: (lo, lon, {"units": ulon} if ulon is not None else {})},
    )  # fmt: skip
    ds.to_netcdf(p)
    try:
        g = load_current_grid(p)
    except CurrentFileError as exc:
        _one_line(exc)
        return
    assert np.all(np.abs(g.lat) <= 90) and np.all(np.abs(g.lon) <= 360)
    assert np.all(np.diff(g.lat) > 0) and np.all(np.diff(g.lon) > 0)


@pytest.fixture(scope="module")
def env():
    from auvctl.env.gym_env import AUVAvoidEnv

    e = AUVAvoidEnv()
    e.reset(seed=1)
    return e


actions = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=5),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.text(max_size=2), min_size=3, max_size=3),
)


@FAST
@given(actions)
def test_env_actions_step_or_are_refused(env, action):
    from auvctl.env.gym_env import ResetNeeded

    env.reset(seed=3)
    try:
        a = np.asarray(action)
    except ValueError:
        return
    try:
        obs, reward, *_ = env.step(a)
    except (ValueError, ResetNeeded) as exc:
        _one_line(exc)
        return
    assert a.shape == (3,) and np.all(np.isfinite(a.astype(float)))
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)


seeds = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.floats(allow_nan=True),
    st.text(max_size=3),
)


@FAST
@given(seeds)
def test_env_seeds_reset_or_are_refused(env, seed):
    try:
        obs, info = env.reset(seed=seed)
    except (ValueError, TypeError) as exc:
        _one_line(exc)
        return
    assert not isinstance(seed, bool) and isinstance(seed, int) and 0 <= seed < 2**63
    assert np.all(np.isfinite(obs)) and info["episode_seed"] == seed
