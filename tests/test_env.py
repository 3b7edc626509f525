import gymnasium as gym
import numpy as np
import pytest

import auvctl  # noqa: F401  (registers auvctl/AUVAvoid-v0)
from auvctl.control import present
from auvctl.env import OUTCOMES, REWARD_TERMS, make_config
from auvctl.env.gym_env import AUVAvoidEnv
from auvctl.env.vector import AUVAvoidVectorEnv, make_sb3_vec_env


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenario": "static"},
        {"scenario": "high-speed", "risk": "dcpa"},
        {"scenario": "low-speed", "risk": "tcpa", "current": "none"},
    ],
)
def test_checkers_pass(kwargs):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = AUVAvoidEnv(**kwargs)
    check_env(env)
    sb3_check_env(env)


def test_registered_with_gymnasium():
    env = gym.make("auvctl/AUVAvoid-v0", scenario="low-speed", risk="cti", current="cmems-scs")
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs) and info["outcome"] == "running"
    env.close()


def _rollout(env, seed, steps=200, action_seed=0):
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 3))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_same_seed_same_episode():
    a = _rollout(AUVAvoidEnv(scenario="high-speed"), 7)
    b = _rollout(AUVAvoidEnv(scenario="high-speed"), 7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    c = _rollout(AUVAvoidEnv(scenario="high-speed"), 8)
    assert not np.array_equal(a[0][0], c[0][0])


def test_batched_equals_single_episode_by_episode():
    n, steps, seed = 3, 400, 100
    cfg = make_config("high-speed", time_limit=15.0)  # short episodes: autoresets happen
    vec = AUVAvoidVectorEnv(num_envs=n, config=cfg, autoreset_mode="same_step")
    singles = [AUVAvoidEnv(config=cfg) for _ in range(n)]
    obs_v, _ = vec.reset(seed=seed)
    for i, e in enumerate(singles):
        e.reset(seed=seed + i)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 3))
        obs_v, rew_v, term_v, trunc_v, info = vec.step(a)
        for i, e in enumerate(singles):
            o, r, te, tr, _ = e.step(a[i])
            assert r == rew_v[i] and te == term_v[i] and tr == trunc_v[i]
            if te or tr:
                assert np.array_equal(info["final_obs"][i], o)
                o, _ = e.reset()
                resets += 1
            assert np.array_equal(o, obs_v[i])
    assert resets >= n  # episodes ended and restarted on both sides


def test_next_step_autoreset_equals_single_episodes():
    n, steps, seed = 3, 400, 100
    cfg = make_config("high-speed", time_limit=15.0)
    vec = AUVAvoidVectorEnv(num_envs=n, config=cfg)  # gymnasium's default: NEXT_STEP
    singles = [AUVAvoidEnv(config=cfg) for _ in range(n)]
    vec.reset(seed=seed)
    for i, e in enumerate(singles):
        e.reset(seed=seed + i)
    ended = [False] * n
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n, 3))
        obs_v, rew_v, term_v, trunc_v, _ = vec.step(a)
        for i, e in enumerate(singles):
            if ended[i]:  # this step resets the slot: its action is ignored
                o, _ = e.reset()
                assert rew_v[i] == 0.0 and not term_v[i] and not trunc_v[i]
                ended[i] = False
                resets += 1
            else:
                o, r, te, tr, _ = e.step(a[i])
                assert r == rew_v[i] and te == term_v[i] and tr == trunc_v[i]
                ended[i] = te or tr
            assert np.array_equal(o, obs_v[i])
    assert resets >= n


def test_gymnasium_vector_wrappers_accept_the_vector_env():
    from gymnasium.wrappers.vector import NormalizeObservation

    venv = NormalizeObservation(AUVAvoidVectorEnv(num_envs=2, scenario="static"))
    obs, _ = venv.reset(seed=0)
    obs, *_ = venv.step(np.zeros((2, 3)))
    assert obs.shape == (2, venv.single_observation_space.shape[0])
    with pytest.raises(ValueError, match="autoreset_mode"):
        AUVAvoidVectorEnv(num_envs=2, autoreset_mode="sometimes")


def test_hostile_actions_are_clipped_or_rejected():
    """Finite values outside [-1, 1] are clipped; NaN, +-inf, strings and other shapes are
    refused with a ValueError; a step after the episode ended needs a reset."""
    from gymnasium.error import ResetNeeded

    env = AUVAvoidEnv(scenario="static")
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(3))
    env.reset(seed=0)
    for a in ([1e300, -1e300, 1e9], [1e9, 1e9, -1e9], [-1e300, 0, 0]):
        obs, r, *_ = env.step(np.array(a))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
    u = env.core.sim.u[0]
    assert env.core.model.u_min[0] <= u[0] <= env.core.model.u_max[0]
    for bad in ([0.0, np.nan, 0.0], [np.inf, 0.0, 0.0], [0.0, 0.0, -np.inf]):
        with pytest.raises(ValueError, match="not finite"):
            env.step(np.array(bad))
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "environment.md").read_text()
    assert "NaN, +inf and -inf are **rejected**" in " ".join(page.split())  # as the docs say
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="numbers"):
        env.step(np.array(["1", "0", "0"]))
    env.reset(seed=0)
    while True:
        *_, term, trunc, _ = env.step(np.array([1.0, 1.0, 0.0]))
        if term or trunc:
            break
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(3))


def test_vector_actions_must_have_shape_n_by_3():
    from auvctl.env.config import make_config
    from auvctl.env.engine import AUVAvoidCore

    core = AUVAvoidCore(make_config("static"), n=3)
    for i in range(3):
        core.reset_env(i, i)
    core.refresh()
    core.step(np.zeros((3, 3)))
    for bad in (np.zeros((3, 1)), np.zeros(9), np.zeros((1, 9)), np.zeros((9,)).reshape(9, 1)):
        with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
            core.step(bad)
    with pytest.raises(ValueError, match="numbers"):
        core.step(np.full((3, 3), "a"))


def test_random_rollouts_never_crash_and_end_with_a_reason():
    env = AUVAvoidEnv(scenario="high-speed")
    rng = np.random.default_rng(3)
    seen = set()
    for ep in range(15):
        obs, _ = env.reset(seed=1000 + ep)
        while True:
            obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 3))
            assert env.observation_space.contains(obs)
            terms = info["reward_terms"]
            assert set(terms) == set(REWARD_TERMS)
            assert r == pytest.approx(sum(terms.values()))
            if term or trunc:
                assert info["outcome"] in OUTCOMES and info["outcome"] != "running"
                seen.add(info["outcome"])
                break
    assert seen  # some terminal reasons observed


def _fresh(**kw):
    env = AUVAvoidEnv(scenario="static", **kw)
    env.reset(seed=5)
    return env


def test_collision_terminates():
    env = _fresh()
    c = env.core
    x = c.sim.x[0]
    c.obstacles.pos[0, 0] = x[:3] + 0.5  # inside the AUV
    _, _, term, _, info = env.step(np.zeros(3))
    assert term and info["outcome"] == "collision" and info["reward_terms"]["terminal"] < 0


def test_goal_reached_terminates():
    env = _fresh()
    env.core.goal[0] = env.core.sim.x[0, :3] + [0.5, 0.0, 0.0]
    _, _, term, _, info = env.step(np.zeros(3))
    assert term and info["outcome"] == "success"
    assert info["reward_terms"]["goal"] == env.config.reward.r_goal


def test_leaving_the_workspace_terminates():
    env = _fresh()
    env.core.sim.x[0, 2] = env.config.scenario.box.z[0] - 1.0  # above the top of the box
    _, _, term, _, info = env.step(np.zeros(3))
    assert term and info["outcome"] == "left_workspace"


def test_numerical_failure_terminates():
    env = _fresh()
    env.core.sim.x[0, 6] = 1e6  # runaway speed
    _, _, term, _, info = env.step(np.zeros(3))
    assert term and info["outcome"] == "numerical_failure"


def test_time_limit_truncates():
    env = AUVAvoidEnv(scenario="static", time_limit=1.0, current="none")
    env.reset(seed=2)
    ends = []
    for _ in range(10):
        _, _, term, trunc, info = env.step(np.array([0.0, 0.0, 0.0]))
        ends.append(term or trunc)
    assert trunc and not term and info["outcome"] == "timeout" and ends == [False] * 9 + [True]


def test_info_carries_the_world_state():
    env = _fresh()
    _, _, _, _, info = env.step(np.zeros(3))
    assert info["auv_state"].shape == (12,) and info["goal"].shape == (3,)
    ob = info["obstacles"]  # fixed size over the slots, with a mask
    slots = env.config.scenario.slots
    assert ob["pos"].shape == (slots, 3) and ob["radius"].shape == ob["active"].shape == (slots,)
    real = present(ob)
    assert 1 <= len(real["radius"]) == int(ob["active"].sum()) and np.all(real["radius"] > 0)
    assert info["current"].shape == (3,) and isinstance(info["current_valid"], bool)


@pytest.mark.parametrize("mode", ["sync", "async", "vector_entry_point"])
def test_gymnasium_vector_modes(mode):
    import gymnasium as gym

    venv = gym.make_vec("auvctl/AUVAvoid-v0", num_envs=3, vectorization_mode=mode,
                        scenario="static", time_limit=1.0)  # fmt: skip
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (3, venv.single_observation_space.shape[0])
    # every mode gives the single environment's info, stacked over the 3 envs
    ob = infos["obstacles"]
    k = ob["pos"].shape[1]
    assert ob["pos"].shape == ob["vel"].shape == (3, k, 3)
    assert ob["radius"].shape == ob["active"].shape == (3, k) and ob["active"].any(axis=1).all()
    assert infos["truth"]["obstacles"]["pos"].shape == (3, k, 3)
    assert infos["start"].shape == infos["goal"].shape == (3, 3)
    assert infos["cost"].shape == infos["min_clearance"].shape == (3,)
    assert len(infos["origin"]) == 3
    ended = False
    for _ in range(12):  # past an episode's end: every mode resets it
        obs, _, term, trunc, _ = venv.step(np.zeros((3, 3), dtype=np.float32))
        ended |= bool(np.any(term | trunc))
    assert ended and obs.shape[0] == 3 and np.all(np.isfinite(obs))
    venv.close()


def test_risk_can_be_removed_from_the_observation():
    a = _fresh()
    b = _fresh(observation={"risk_in_obs": False})
    oa, *_ = a.step(np.zeros(3))
    ob, *_ = b.step(np.zeros(3))
    risk_slots = [21 + 10 * s + 9 for s in range(5)]
    assert np.all(ob[risk_slots] == 0.0)
    mask = np.ones(oa.size, bool)
    mask[risk_slots] = False
    assert np.array_equal(oa[mask], ob[mask])


def test_sb3_vec_env():
    venv = make_sb3_vec_env(num_envs=4, scenario="static", time_limit=2.0, seed=0)
    obs = venv.reset()
    assert obs.shape == (4, venv.observation_space.shape[0])
    done_seen = False
    for _ in range(25):
        venv.step_async(np.zeros((4, 3)))
        obs, _, done, infos = venv.step_wait()
        if done.any():
            i = int(np.flatnonzero(done)[0])
            assert "terminal_observation" in infos[i] and infos[i]["TimeLimit.truncated"]
            ep = infos[i]["episode"]  # SB3's Monitor statistics
            assert ep["l"] == 20 and isinstance(ep["r"], float) and ep["t"] >= 0
            done_seen = True
    assert done_seen


def test_sb3_logs_episode_returns_without_a_monitor(tmp_path):
    from stable_baselines3 import PPO

    from auvctl.env import make_sb3_vec_env as exported

    venv = exported(num_envs=4, scenario="static", time_limit=2.0, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert len(model.ep_info_buffer) > 0 and "r" in model.ep_info_buffer[0]


def test_bad_env_arguments():
    with pytest.raises(ValueError, match="unknown scenario"):
        AUVAvoidEnv(scenario="deep")
    with pytest.raises(ValueError, match="unknown risk"):
        AUVAvoidEnv(risk="ttc")
    with pytest.raises(ValueError, match="unknown current"):
        AUVAvoidEnv(current="tidal-bore")


def test_info_carries_a_safe_rl_cost():
    from auvctl.env.engine import AUVAvoidCore

    core = AUVAvoidCore(make_config("static"), n=1)
    core.reset_env(0, 3)
    core.refresh()
    assert core.info(0)["cost"] == 0.0
    pos, r = core.obstacles.pos[0, 0], core.obstacles.radius[0, 0]
    core.sim.x[0, :3] = pos + np.array([r + 0.8 + 0.5, 0.0, 0.0])  # 0.5 m from its surface
    core.refresh()
    assert core.info(0)["cost"] == 1.0 and core.info(0)["outcome"] == "running"


def test_render_modes():
    import gymnasium as gym

    env = gym.make("auvctl/AUVAvoid-v0", scenario="low-speed", render_mode="rgb_array")
    env.reset(seed=1)
    for _ in range(5):
        env.step(np.array([0.5, 0.0, 0.0]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something is drawn
    quiet = gym.make("auvctl/AUVAvoid-v0", render_mode=None)  # SB3's make_vec_env passes it
    quiet.reset(seed=1)
    assert quiet.render() is None
    from auvctl.env.gym_env import AUVAvoidEnv

    with pytest.raises(ValueError, match="render_mode 'ansi'"):
        AUVAvoidEnv(render_mode="ansi")


def test_risk_config_as_a_dict_as_a_policy_sidecar_gives_it():
    cfg = make_config("static", risk_config={"dcpa_range": 7.0, "cti": {"k1": 0.4}})
    assert cfg.risk_config.dcpa_range == 7.0 and cfg.risk_config.cti.k1 == 0.4
    assert cfg.risk_config.cti.k2 == 0.1  # the rest as default


def test_frames_reuse_one_figure_and_leave_nothing_behind():
    """render() keeps one figure and redraws only what moves (blitting): each frame is the
    frame a new figure draws of the same state, pixel for pixel."""
    from auvctl.env.render import render_frame

    env = AUVAvoidEnv(scenario="high-speed", render_mode="rgb_array", sonar={"mode": "sonar"})
    env.reset(seed=2)
    first = env.render()
    renderer = env._renderer
    for _ in range(30):
        env.step(np.array([0.8, 0.3, 0.0]))
    frame = env.render()
    assert env._renderer is renderer and not np.array_equal(frame, first)
    fresh = render_frame(env.core, 0, np.array(env._trail).reshape(-1, 3))
    assert np.array_equal(frame, fresh)
