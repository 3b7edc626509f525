"""What other RL libraries need of the environments: fixed-type infos (no None or NaN),
copies that continue the same episode, gymnasium's whole vector contract, SB3's infos.
SB3 trains through both of its paths."""

from __future__ import annotations

import copy
import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import auvctl  # noqa: F401  (registers the id)
from auvctl.env.gym_env import AUVAvoidEnv
from auvctl.env.vector import AUVAvoidVectorEnv


def leaves(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every leaf of a nested info dict by its dotted key."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def assert_no_none_or_nan(info: dict[str, Any]) -> None:
    for key, v in leaves(info).items():
        assert v is not None, key
        a = np.asarray(v)
        if a.dtype.kind == "f":
            assert np.isfinite(a).all(), key
        elif a.dtype == object:
            assert all(x is not None for x in a.ravel()), key


@pytest.mark.parametrize("current", ["none", "synthetic", "cmems-scs"])
def test_infos_hold_no_none_or_nan(current):
    env = AUVAvoidEnv(scenario="static", current=current, time_limit=2.0)
    _, info = env.reset(seed=4)
    assert_no_none_or_nan(info)
    assert info["origin"].shape == (2,) and info["origin_valid"] == (current == "cmems-scs")
    venv = AUVAvoidVectorEnv(num_envs=2, scenario="static", current=current, time_limit=2.0)
    _, infos = venv.reset(seed=4)
    assert_no_none_or_nan(infos)
    for _ in range(25):  # past the end: the reset slots' infos too
        *_, infos = venv.step(np.zeros((2, 3)))
        assert_no_none_or_nan(infos)


def _play(env: Any, actions: np.ndarray) -> list[Any]:
    out = []
    for a in actions:
        out.append(env.step(a))
    return out


def _same(a: Any, b: Any) -> bool:
    """Bit-for-bit equality of step results (nested tuples, dicts, arrays)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) and a.dtype == object:
        return a.shape == b.shape and all(
            _same(x, y) for x, y in zip(a.ravel(), b.ravel(), strict=True)
        )
    return np.array_equal(np.asarray(a), np.asarray(b))


COPIES = {
    "pickle": lambda e: pickle.loads(pickle.dumps(e)),
    "deepcopy": copy.deepcopy,
}


@pytest.mark.parametrize("how", ["pickle", "deepcopy", "cloudpickle"])
@pytest.mark.parametrize("scenario", ["high-speed", "hard"])
def test_a_copied_env_continues_the_same_episode(how, scenario):
    if how == "cloudpickle":
        cp = pytest.importorskip("cloudpickle")
        dup = lambda e: cp.loads(cp.dumps(e))  # noqa: E731
    else:
        dup = COPIES[how]
    kw: dict[str, Any] = {"scenario": "high-speed"}
    if scenario == "hard":  # every stateful part on: sonar tracks, estimate, faults, plant
        kw.update(sonar={"mode": "sonar"}, current_knowledge={"mode": "estimate"},
                  faults={"delay": 0.3, "stuck_fin": True}, mismatch={"level": 0.2})  # fmt: skip
    env = gym.make("auvctl/AUVAvoid-v0", max_episode_steps=400, **kw)
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    _play(env, rng.uniform(-1, 1, (30, 3)))
    twin = dup(env)
    actions = rng.uniform(-1, 1, (40, 3))
    assert _same(_play(env, actions), _play(twin, actions))
    assert _same(env.reset(), twin.reset())  # the seed streams continue alike too


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_a_copied_vector_env_continues_the_same_episodes(how, mode):
    venv = AUVAvoidVectorEnv(num_envs=3, scenario="static", time_limit=1.5, autoreset_mode=mode)
    venv.reset(seed=21)
    rng = np.random.default_rng(1)
    _play(venv, rng.uniform(-1, 1, (8, 3, 3)))
    twin = COPIES[how](venv)
    actions = rng.uniform(-1, 1, (20, 3, 3))  # past the episodes' ends: autoresets too
    assert _same(_play(venv, actions), _play(twin, actions))


def flat_keys(infos: dict[str, Any]) -> set[str]:
    return set(leaves(infos))


def test_the_three_vector_modes_give_the_same_flattened_info_keys():
    keys, frames = {}, {}
    for mode in ("sync", "async", "vector_entry_point"):
        venv = gym.make_vec("auvctl/AUVAvoid-v0", num_envs=2, vectorization_mode=mode,
                            scenario="static", time_limit=1.0, render_mode="rgb_array")  # fmt: skip
        _, infos = venv.reset(seed=0)
        *_, step_infos = venv.step(np.zeros((2, 3), dtype=np.float32))
        keys[mode] = (flat_keys(infos), flat_keys(step_infos))
        frames[mode] = venv.render()
        venv.close()
    assert keys["vector_entry_point"] == keys["sync"] == keys["async"]
    assert "truth.current_model.model" in keys["sync"][0] and "_outcome" in keys["sync"][0]
    for mode, f in frames.items():
        assert len(f) == 2 and f[0].shape[2] == 3 and f[0].dtype == np.uint8, mode


def test_same_step_final_info_keys_match_sync():
    keys = {}
    for mode in ("sync", "vector_entry_point"):
        venv = gym.make_vec("auvctl/AUVAvoid-v0", num_envs=2, vectorization_mode=mode,
                            scenario="static", time_limit=0.5,
                            **({"vector_kwargs": {"autoreset_mode": "SameStep"}} if mode == "sync"
                               else {"autoreset_mode": "same_step"}))  # fmt: skip
        venv.reset(seed=0)
        for _ in range(6):
            *_, term, trunc, infos = venv.step(np.zeros((2, 3), dtype=np.float32))
            if (term | trunc).any():
                break
        keys[mode] = flat_keys(infos)
        venv.close()
    assert keys["vector_entry_point"] == keys["sync"]


def test_autoreset_disabled_needs_the_caller_to_reset():
    from gymnasium.error import ResetNeeded
    from gymnasium.vector import AutoresetMode

    venv = gym.make_vec("auvctl/AUVAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.DISABLED, scenario="static",
                        time_limit=0.5)  # fmt: skip
    assert venv.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    venv.reset(seed=3)
    for _ in range(5):
        *_, term, trunc, _ = venv.step(np.zeros((2, 3)))
    assert (term | trunc).all()
    with pytest.raises(ResetNeeded, match="reset_mask"):
        venv.step(np.zeros((2, 3)))
    mask = np.array([True, False])
    _, infos = venv.reset(options={"reset_mask": mask})
    assert infos["_outcome"].tolist() == [True, False] and infos["outcome"][0] == "running"
    with pytest.raises(ResetNeeded):
        venv.step(np.zeros((2, 3)))
    venv.reset(options={"reset_mask": ~mask})
    venv.step(np.zeros((2, 3)))


def test_max_episode_steps_reads_as_a_timeout():
    env = gym.make("auvctl/AUVAvoid-v0", scenario="static", max_episode_steps=20)
    obs, _ = env.reset(seed=5)
    for _ in range(20):
        obs, _, term, trunc, info = env.step(np.zeros(3))
    assert trunc and not term and info["outcome"] == "timeout"
    assert obs[20] == pytest.approx(1.0)  # elapsed steps / the step limit
    venv = gym.make_vec("auvctl/AUVAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        scenario="static", max_episode_steps=20)  # fmt: skip
    venv.reset(seed=5)
    for _ in range(20):
        *_, trunc, infos = venv.step(np.zeros((2, 3)))
    assert trunc.all() and infos["outcome"].tolist() == ["timeout"] * 2


# ----------------------------------------------------------------------------- SB3
def _finite_rollout(model: Any) -> None:
    buf = model.rollout_buffer
    for a in (buf.observations, buf.actions, buf.rewards, buf.values, buf.log_probs):
        assert np.isfinite(a).all()


def test_sb3_adapter_infos_spec_and_monitor():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from auvctl.env import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=2, seed=0, scenario="static", time_limit=0.5)
    assert venv.get_attr("spec")[0].id == "auvctl/AUVAvoid-v0"
    assert venv.env_is_wrapped(Monitor) == [True, True]
    venv.reset()
    seen_end = False
    for _ in range(6):
        venv.step_async(np.zeros((2, 3)))
        _, _, dones, infos = venv.step_wait()
        for info, done in zip(infos, dones, strict=True):
            assert info["outcome"] in ("running", "timeout") and info["cost"] in (0.0, 1.0)
            if done:
                seen_end = True
                assert info["outcome"] == "timeout" and "terminal_observation" in info
    assert seen_end
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "not wrapped with a Monitor" warning
        mean, _ = evaluate_policy(model, venv, n_eval_episodes=2)
    assert np.isfinite(mean)


def test_sb3_ppo_trains_through_both_paths():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from auvctl.env import make_sb3_vec_env

    paths = {
        "adapter": make_sb3_vec_env(num_envs=4, seed=0, scenario="static", time_limit=10.0),
        "make_vec_env": make_vec_env("auvctl/AUVAvoid-v0", n_envs=2, seed=0,
                                     env_kwargs={"scenario": "static", "time_limit": 10.0}),
    }  # fmt: skip
    for name, venv in paths.items():
        model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=1, seed=0)
        model.learn(1024)
        assert model.num_timesteps >= 1024, name
        _finite_rollout(model)


@pytest.mark.slow
def test_tianshou_collects_into_a_buffer_without_nan():
    """tianshou's collector checks its buffer for NaN (its trainer raises
    MalformedBufferError on any): the infos must stack without None or NaN."""
    pytest.importorskip("tianshou")
    pytest.importorskip("pettingzoo")  # tianshou.env imports it
    from tianshou.algorithm.algorithm_base import RandomActionPolicy
    from tianshou.data import Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv

    envs = DummyVectorEnv([lambda: gym.make("auvctl/AUVAvoid-v0", scenario="static",
                                            time_limit=5.0) for _ in range(2)])  # fmt: skip
    buf = VectorReplayBuffer(2000, 2)
    collector = Collector(RandomActionPolicy(envs.action_space[0]), envs, buf,
                          raise_on_nan_in_buffer=True)  # fmt: skip
    collector.reset()
    stats = collector.collect(n_step=400)  # past episode ends: resets too
    assert stats.n_collected_steps >= 400 and stats.n_collected_episodes >= 2
    assert not buf.hasnull()


@pytest.mark.slow
def test_skrl_ppo_trains_with_a_finite_memory():
    pytest.importorskip("skrl")
    torch = pytest.importorskip("torch")
    from skrl.agents.torch.ppo import PPO
    from skrl.envs.wrappers.torch import wrap_env
    from skrl.memories.torch import RandomMemory
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
    from skrl.trainers.torch import SequentialTrainer
    from torch import nn

    class Policy(GaussianMixin, Model):
        def __init__(self, obs: Any, act: Any) -> None:
            Model.__init__(self, observation_space=obs, action_space=act, device="cpu")
            GaussianMixin.__init__(self, clip_actions=True)
            self.net = nn.Sequential(nn.Linear(self.num_observations, 32), nn.Tanh(),
                                     nn.Linear(32, self.num_actions))  # fmt: skip
            self.log_std = nn.Parameter(torch.zeros(self.num_actions))

        def compute(self, inputs: dict, role: str = "") -> tuple:
            return self.net(inputs["observations"]), {"log_std": self.log_std}

    class Value(DeterministicMixin, Model):
        def __init__(self, obs: Any, act: Any) -> None:
            Model.__init__(self, observation_space=obs, action_space=act, device="cpu")
            DeterministicMixin.__init__(self)
            self.net = nn.Sequential(nn.Linear(self.num_observations, 32), nn.Tanh(),
                                     nn.Linear(32, 1))  # fmt: skip

        def compute(self, inputs: dict, role: str = "") -> tuple:
            return self.net(inputs["observations"]), {}

    venv = gym.make_vec("auvctl/AUVAvoid-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        scenario="static", time_limit=5.0)  # fmt: skip
    env = wrap_env(venv, wrapper="gymnasium")
    mem = RandomMemory(memory_size=64, num_envs=env.num_envs, device="cpu")
    spaces = (env.observation_space, env.action_space)
    agent = PPO(models={"policy": Policy(*spaces), "value": Value(*spaces)}, memory=mem,
                observation_space=spaces[0], action_space=spaces[1], device="cpu",
                cfg={"rollouts": 64, "learning_epochs": 1, "mini_batches": 1})  # fmt: skip
    cfg = {"timesteps": 2048, "headless": True, "disable_progressbar": True}
    trainer = SequentialTrainer(env=env, agents=agent, cfg=cfg)
    trainer.train()
    for name in ("observations", "actions", "rewards", "values", "log_prob", "returns"):
        assert torch.isfinite(mem.get_tensor_by_name(name).float()).all(), name
