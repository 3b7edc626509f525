import numpy as np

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
