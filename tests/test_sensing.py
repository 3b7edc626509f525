"""What controllers are told of the current (auvctl.world.sensing) and what they never see."""

import numpy as np
import pytest

from auvctl.env import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.env.episode import play_episode
from auvctl.env.gym_env import AUVAvoidEnv
from auvctl.env.layout import CURRENT_FEATURES, SCALE_CURRENT, observation_names
from auvctl.world.scenarios import get_scenario
from auvctl.world.sensing import CurrentKnowledge


def _core(mode, n=3, seeds=(5, 6, 5)):
    sc = get_scenario("low-speed").with_overrides(current_knowledge={"mode": mode})
    core = AUVAvoidCore(make_config(sc), n=n)
    for i, s in enumerate(seeds):
        core.reset_env(i, s)
    core.refresh()
    return core


def _told(core, i):
    names = observation_names(core.config.observation.k_nearest)
    obs = dict(zip(names, core.observe()[i], strict=True))
    return np.array([obs[k] for k in CURRENT_FEATURES])


def test_truth_is_the_default_and_tells_the_true_current():
    core = _core("truth")
    for i in range(3):
        info = core.info(i)
        assert np.array_equal(info["current"], info["truth"]["current"])


def test_none_tells_zeros_and_the_plant_still_drifts():
    core = _core("none")
    for _ in range(5):
        core.step(np.zeros((3, 3)))
    info = core.info(0)
    assert np.all(info["current"] == 0) and np.all(_told(core, 0) == 0)
    assert np.linalg.norm(info["truth"]["current"]) > 0.01


def test_estimate_is_biased_noisy_and_the_same_for_every_method():
    core = _core("estimate")
    errs = []
    for _ in range(600):
        core.step(np.zeros((3, 3)))
        errs.append(core.vc_known - core.vc)
    errs = np.array(errs)  # (T, N, 3)
    assert np.array_equal(errs[:, 0], errs[:, 2])  # same episode seed: the same errors
    assert not np.allclose(errs[:, 0], errs[:, 1])  # another seed: others
    assert np.all(np.abs(errs[:, :, :2]).max(axis=0) > 1e-3)
    assert np.all(np.abs(errs[:, :, :2]).max(axis=0) < 0.5)
    # the observation carries the estimate, in the body frame (as the truth before)
    assert np.linalg.norm(_told(core, 0)) == pytest.approx(
        np.linalg.norm(core.vc_known[0]) / SCALE_CURRENT, rel=1e-5
    )


def test_estimate_state_survives_a_snapshot():
    a = _core("estimate")
    for _ in range(7):
        a.step(np.zeros((3, 3)))
    snap = a.snapshot()
    assert "estimator.bias" in snap and "estimator.error" in snap
    b = _core("estimate", seeds=(1, 2, 3))
    b.restore(snap)
    for _ in range(5):
        a.step(np.zeros((3, 3)))
        b.step(np.zeros((3, 3)))
    assert np.array_equal(a.vc_known, b.vc_known)
    assert "estimator.bias" not in _core("truth").snapshot()  # nothing new without it


def test_a_controller_never_sees_the_truth():
    env = AUVAvoidEnv(config=make_config("static"))
    seen = []

    def act(obs, info):
        seen.append(set(info))
        return np.zeros(3)

    full = []
    end = play_episode(env, act, 3, on_reset=lambda i: full.append(set(i)))
    assert end.steps > 0 and all("truth" not in k for k in seen)
    assert "truth" in full[0]


def test_bad_knowledge_is_refused():
    with pytest.raises(ValueError, match="choose from truth, none, estimate"):
        CurrentKnowledge(mode="psychic")
    with pytest.raises(ValueError, match="noise_tau"):
        CurrentKnowledge(noise_tau=0.0)


def test_the_vector_env_tells_what_the_single_env_tells():
    from auvctl.env.vector import AUVAvoidVectorEnv

    sc = get_scenario("low-speed").with_overrides(current_knowledge={"mode": "none"})
    venv = AUVAvoidVectorEnv(num_envs=2, config=make_config(sc))
    _, infos = venv.reset(seed=5)
    assert np.all(infos["current"] == 0)
    assert np.linalg.norm(infos["truth"]["current"], axis=1).min() > 0


def test_controllers_get_a_config_without_faults_or_estimate_errors():
    from auvctl.env.episode import controller_config

    sc = get_scenario("static").with_overrides(
        faults={"delay": 0.3}, current_knowledge={"mode": "estimate"}, mismatch={"level": 0.2}
    )
    seen = controller_config(make_config(sc)).scenario
    assert not seen.faults.active and seen.current_knowledge.mode == "truth"
    assert not seen.mismatch.active
    assert seen.obstacles == sc.obstacles and seen.dt == sc.dt
