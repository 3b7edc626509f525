import numpy as np
import pytest

from auvctl.baselines.capf_td3.guidance import CAPFGuidance
from auvctl.baselines.capf_td3.wrapper import CAPFTD3Env
from auvctl.env.gym_env import AUVAvoidEnv


def test_capf_command_respects_the_turn_rate_limit():
    env = AUVAvoidEnv(scenario="static")
    _, info = env.reset(seed=3)
    g = CAPFGuidance()
    sc = env.config.scenario
    prev = None
    for _ in range(50):
        psi, gamma = g.command(info, sc.dt, sc.sensing_range, sc.auv_radius, sc.box.z)
        if prev is not None:
            assert abs(psi - prev) <= g.cfg.turn_rate_max * sc.dt + 1e-12
        assert abs(gamma) <= g.cfg.gamma_max + 1e-12
        prev = psi
        _, _, _, _, info = env.step(np.zeros(3))


def test_wrapper_spaces_and_zero_correction_follows_the_capf_path():
    from stable_baselines3.common.env_checker import check_env

    env = CAPFTD3Env(AUVAvoidEnv(scenario="static"))
    check_env(env)
    obs, _ = env.reset(seed=8)
    assert obs.shape == env.observation_space.shape
    outcome = None
    for _ in range(2000):
        obs, _, term, trunc, info = env.step(np.zeros(3))  # pure C-APF
        assert "path" in info["reward_terms"] and info["reward_terms"]["path"] == 0.0
        if term or trunc:
            outcome = info["outcome"]
            break
    assert outcome in ("success", "timeout")


def _tiny_td3(**kw):
    import dataclasses

    from auvctl.baselines.capf_td3.train import TD3Config

    base = TD3Config(
        scenarios=("static",),
        envs_per_scenario=2,
        hidden=(32, 32),
        buffer_size=2_000,
        batch_size=32,
        prefill=40,
        eval_every=40,
        checkpoint_every=40,
        eval_episodes=1,
        total_steps=600,
        env={"start_goal_distance": (20.0, 25.0), "time_limit": 30.0},
    )
    return dataclasses.replace(base, **kw)


def test_td3_checkpoint_round_trip_and_controller(tmp_path):
    import torch

    from auvctl.baselines.capf_td3 import make_controller
    from auvctl.baselines.capf_td3.train import TD3Trainer
    from auvctl.world.scenarios import get_scenario

    cfg = _tiny_td3(env={})  # a policy for compare may not carry world settings
    tr = TD3Trainer(cfg, tmp_path / "t", log=lambda m: None)
    tr.train()
    assert tr.env_steps >= 600
    assert (tmp_path / "t" / "eval.csv").exists()
    # the numpy controller acts like the torch actor on the augmented observation
    ctrl = make_controller(weights=tmp_path / "t" / "policy")
    env = CAPFTD3Env(AUVAvoidEnv(scenario="static", **cfg.env), cfg.wrapper)
    obs_aug, info = env.reset(seed=5)
    ctrl.reset(5, {**info, "config": env.env.config})
    with torch.no_grad():
        ref = tr.model.policy.actor(torch.from_numpy(obs_aug[None]))[0].numpy()
    raw_obs = obs_aug[: -CAPFTD3Env.N_EXTRA]
    a = ctrl.act(raw_obs, info)
    assert np.allclose(ctrl._a, ref, atol=1e-5)
    assert np.allclose(a, env.env_action(ref), atol=1e-5)
    assert get_scenario("static").dt == env.env.config.scenario.dt

    # resume: networks, optimisers, buffer and counters come back
    tr2 = TD3Trainer(cfg, tmp_path / "t", log=lambda m: None)
    tr2.load()
    assert tr2.decisions == tr.decisions
    assert tr2.model.replay_buffer.pos == tr.model.replay_buffer.pos
    for (k1, v1), (k2, v2) in zip(
        tr.model.policy.state_dict().items(), tr2.model.policy.state_dict().items(), strict=True
    ):
        assert k1 == k2 and torch.equal(v1, v2)
    n = tr.model.replay_buffer.pos
    assert np.array_equal(tr2.model.replay_buffer.rewards[:n], tr.model.replay_buffer.rewards[:n])
    tr2.train(total_steps=900)
    assert tr2.env_steps >= 900


def test_td3_resume_refuses_another_configuration(tmp_path):
    import pytest

    from auvctl.baselines.capf_td3.train import TD3Trainer

    TD3Trainer(_tiny_td3(total_steps=300), tmp_path / "r", log=lambda m: None).train()
    other = TD3Trainer(_tiny_td3(total_steps=300, batch_size=16), tmp_path / "r")
    with pytest.raises(ValueError, match="another configuration"):
        other.load()


@pytest.mark.slow  # 45 s; the fast suite keeps the trainer's round trip and resume
def test_a_short_td3_training_improves_on_a_trivial_task(tmp_path):
    """No obstacles, and the C-APF's cruise speed set too low (0.6 m/s) to reach a goal
    20-25 m away in the 30 s allowed: TD3's speed correction (+0.9 m/s at most) must learn
    to speed up.  (With the default wrapper the untrained actor already follows the C-APF
    to the goal, so there is nothing to improve on a trivial task.)

    Three seeds, since torch's kernels (and so a training's path) differ between CPUs.
    Measured on an Intel Xeon with AVX-512, 30 k env steps: mean return +15.2, +77.4 and
    +41.5 (seeds 0-2; mean +44.7), success 25 % -> 38-100 %.  The test asks every seed to
    improve by more than 5 and their mean by more than 20 (margin 2.2x), and the mean
    success to rise."""
    import dataclasses

    from auvctl.baselines.capf_td3.train import TD3Trainer
    from auvctl.baselines.capf_td3.wrapper import WrapperConfig

    cfg = _tiny_td3(
        hidden=(64, 64),
        buffer_size=20_000,
        batch_size=64,
        prefill=200,
        eval_every=10**9,
        checkpoint_every=10**9,
        eval_episodes=8,
        total_steps=30_000,
        env={
            "obstacles": {"count": (0, 0)},
            "start_goal_distance": (20.0, 25.0),
            "time_limit": 30.0,
        },
        wrapper=WrapperConfig(cruise_speed=0.6, speed_range=0.9),
    )
    gains, before_s, after_s = [], [], []
    for seed in range(3):
        tr = TD3Trainer(
            dataclasses.replace(cfg, seed=seed), tmp_path / f"t{seed}", log=lambda m: None
        )
        before = tr.evaluate()[0]
        tr.train()
        after = tr.evaluate()[0]
        gains.append(after["mean_return"] - before["mean_return"])
        before_s.append(before["success_rate"])
        after_s.append(after["success_rate"])
    assert min(gains) > 5.0 and np.mean(gains) > 20.0, gains
    assert np.mean(after_s) > np.mean(before_s), (before_s, after_s)
