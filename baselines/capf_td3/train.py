"""Training of C-APF-TD3: stable-baselines3's TD3 on :class:`CAPFTD3Env`, resumable.

The SB3 model is always built from the configuration (never ``TD3.load``, which
unpickles).  A checkpoint (:mod:`auvctl.training.checkpoint`: safetensors + JSON) holds the
four networks, both optimisers, the replay buffer, the step counters, the RNG states and
each environment's episode counter; ``--resume`` rebuilds the model and loads them.  The
episodes that were running when the checkpoint was written are started afresh (the
environments' inner state is not saved), so a resumed run is equivalent to, not bit-equal
with, an uninterrupted one.

Before learning, the replay buffer is filled with C-APF roll-outs (corrections drawn from
N(0, ``prefill_noise``)): TD3 starts from the potential field's behaviour instead of
uniform random corrections.  Training episodes use ``episode_seed("train", seed, ...)``,
the periodic deterministic evaluation ``"train-eval"``: never ``compare``'s seeds.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from auvctl.baselines.capf_td3.config import TD3Config
from auvctl.baselines.capf_td3.wrapper import CAPFTD3Env
from auvctl.env.episode import play_episode
from auvctl.env.gym_env import AUVAvoidEnv
from auvctl.seeds import episode_seed
from auvctl.training.base import TrainerBase
from auvctl.training.checkpoint import flatten_state, unflatten_state

TRAIN_COLUMNS = (
    "update",
    "step",
    "wall_s",
    "episodes",
    "mean_return",
    "success_rate",
    "actor_loss",
    "critic_loss",
    "steps_per_s",
)


class _Seeds:
    """Episode seeds of one training slot: ``train`` seeds ``offset, offset + stride, ...``."""

    def __init__(self, seed: int, scenario: str, offset: int, stride: int) -> None:
        self.seed, self.scenario, self.k, self.stride = seed, scenario, offset, stride

    def __call__(self) -> int:
        s = episode_seed("train", self.seed, self.scenario, self.k)
        self.k += self.stride
        return s


def make_env(cfg: TD3Config, scenario: str, seeds: Any = None) -> CAPFTD3Env:
    return CAPFTD3Env(AUVAvoidEnv(scenario=scenario, **cfg.env), cfg.wrapper, seeds)


class TD3Trainer(TrainerBase):
    """C-APF-TD3 training in ``out`` (the files of :class:`~auvctl.training.base.TrainerBase`:
    train.csv, eval.csv, checkpoint, policy, best_policy).  SB3's ``learn`` runs the loop;
    a callback counts decisions, logs episodes and triggers evaluation and checkpoints."""

    config_cls = TD3Config
    train_columns = TRAIN_COLUMNS

    def __init__(self, cfg: TD3Config, out: Path, log: Callable[[str], None] = print) -> None:
        from stable_baselines3 import TD3
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.noise import NormalActionNoise
        from stable_baselines3.common.vec_env import DummyVecEnv

        super().__init__(cfg, out, log)
        self.seeds = [
            _Seeds(cfg.seed, sc, i, cfg.envs_per_scenario)
            for sc in cfg.scenarios
            for i in range(cfg.envs_per_scenario)
        ]
        scen = [sc for sc in cfg.scenarios for _ in range(cfg.envs_per_scenario)]
        self.venv = _ScaleReward(
            DummyVecEnv(
                [
                    lambda sc=sc, s=s: make_env(cfg, sc, s)
                    for sc, s in zip(scen, self.seeds, strict=True)
                ]
            ),
            cfg.reward_scale,
        )
        self.eval_envs = [make_env(cfg, sc) for sc in cfg.scenarios]
        self.model = TD3(
            "MlpPolicy",
            self.venv,
            learning_rate=cfg.learning_rate,
            buffer_size=cfg.buffer_size,
            learning_starts=0,
            batch_size=cfg.batch_size,
            tau=cfg.tau,
            gamma=cfg.gamma,
            train_freq=1,
            gradient_steps=cfg.gradient_steps,
            action_noise=NormalActionNoise(np.zeros(3), cfg.action_noise * np.ones(3)),
            policy_delay=cfg.policy_delay,
            target_policy_noise=cfg.target_policy_noise,
            target_noise_clip=cfg.target_noise_clip,
            policy_kwargs={"net_arch": list(cfg.hidden)},
            seed=cfg.seed,
            device="cpu",
        )
        # its own logger, writing nowhere: SB3's default makes a folder in the system's
        # temporary directory for every training; the losses are read from it in memory
        self.model.set_logger(Logger(folder=None, output_formats=[]))
        self.decisions = 0  # TD3 decisions (all envs), prefill included
        self.finished: list[tuple[float, int]] = []
        self.ep_return = np.zeros(cfg.n_envs)  # unscaled environment reward

    @property
    def env_steps(self) -> int:
        return self.decisions * self.cfg.wrapper.decision_steps

    @property
    def obs_dim(self) -> int:
        return int(self.venv.observation_space.shape[0])

    # --------------------------------------------------------------- data
    def prefill(self) -> None:
        """C-APF roll-outs (small random corrections) into the replay buffer."""
        cfg = self.cfg
        rng = np.random.default_rng(cfg.seed)
        obs = self.venv.reset()
        buf = self.model.replay_buffer
        while self.decisions < cfg.prefill:
            act = np.clip(rng.normal(0.0, cfg.prefill_noise, (cfg.n_envs, 3)), -1, 1)
            new_obs, rew, dones, infos = self.venv.step(act.astype(np.float32))
            nxt = new_obs.copy()
            for i, d in enumerate(dones):
                if d:
                    nxt[i] = infos[i]["terminal_observation"]
            buf.add(obs, nxt, act, rew, dones, infos)
            obs = new_obs
            self.decisions += cfg.n_envs
        self.model._last_obs = obs  # learning continues these episodes

    # ----------------------------------------------------------- evaluate
    def evaluate(self) -> list[dict[str, Any]]:
        """Deterministic policy on the first ``eval_episodes`` "train-eval" seeds."""
        rows = []
        actor = self.model.policy.actor

        def act(obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
            with torch.no_grad():
                return actor(torch.from_numpy(obs[None]))[0].numpy()

        for sc, env in zip(self.cfg.scenarios, self.eval_envs, strict=True):
            ends = [
                play_episode(env, act, episode_seed("train-eval", 0, sc, i), catch=False)
                for i in range(self.cfg.eval_episodes)
            ]
            succ = sum(e.outcome == "success" for e in ends)
            coll = sum(e.outcome == "collision" for e in ends)
            rets = [e.ret for e in ends]
            n = self.cfg.eval_episodes
            rows.append(
                {
                    "scenario": sc,
                    "success_rate": succ / n,
                    "collision_rate": coll / n,
                    "mean_return": float(np.mean(rets)),
                    "episodes": n,
                }
            )
        return rows

    # -------------------------------------------------------- checkpoints
    #: replay-buffer arrays in the checkpoint
    BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")

    def training_state(self) -> tuple[dict[str, Any], dict[str, Any]]:
        pol = self.model.policy
        tensors: dict[str, Any] = {f"policy.{k}": v for k, v in pol.state_dict().items()}
        meta: dict[str, Any] = {
            "opt_actor": flatten_state(pol.actor.optimizer.state_dict(), "opt_actor", tensors),
            "opt_critic": flatten_state(pol.critic.optimizer.state_dict(), "opt_critic", tensors),
            "decisions": self.decisions,
            "num_timesteps": int(self.model.num_timesteps),
            "n_updates": int(self.model._n_updates),
            "episode_k": [s.k for s in self.seeds],
            "numpy_rng": _np_state_to_json(np.random.get_state()),  # noqa: NPY002 (SB3 noise)
        }
        buf = self.model.replay_buffer
        size = buf.buffer_size if buf.full else buf.pos
        for k in self.BUFFER_ARRAYS:
            tensors[f"buffer.{k}"] = np.ascontiguousarray(getattr(buf, k)[:size])
        meta["buffer"] = {"pos": int(buf.pos), "full": bool(buf.full), "size": int(size)}
        tensors["torch_rng"] = torch.get_rng_state()
        return tensors, meta

    def restore_training_state(self, tensors: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        pol = self.model.policy
        pol.load_state_dict(
            {k[7:]: torch.from_numpy(np.array(v)) for k, v in tensors.items() if k[:7] == "policy."}
        )
        pol.actor.optimizer.load_state_dict(
            unflatten_state(meta["opt_actor"], tensors, as_torch=True)
        )
        pol.critic.optimizer.load_state_dict(
            unflatten_state(meta["opt_critic"], tensors, as_torch=True)
        )
        buf = self.model.replay_buffer
        size = int(meta["buffer"]["size"])
        for k in self.BUFFER_ARRAYS:
            getattr(buf, k)[:size] = tensors[f"buffer.{k}"]
        buf.pos, buf.full = int(meta["buffer"]["pos"]), bool(meta["buffer"]["full"])
        self.decisions = int(meta["decisions"])
        self.model.num_timesteps = int(meta["num_timesteps"])
        self.model._n_updates = int(meta["n_updates"])
        for s, k in zip(self.seeds, meta["episode_k"], strict=True):
            s.k = int(k)
        np.random.set_state(_np_state_from_json(meta["numpy_rng"]))  # noqa: NPY002
        torch.set_rng_state(torch.from_numpy(np.array(tensors["torch_rng"])))

    def policy_tensors(self) -> dict[str, Any]:
        """The actor's weights: what the controller loads (with the configuration)."""
        return {f"actor.{k}": v for k, v in self.model.policy.actor.state_dict().items()}

    # ----------------------------------------------------------------- run
    def train(self, total_steps: int | None = None) -> None:
        """Train until ``total_steps`` environment steps (default: the configuration's)."""
        from stable_baselines3.common.callbacks import BaseCallback

        cfg = self.cfg
        total = total_steps or cfg.total_steps
        self.begin(total)
        if self.decisions < cfg.prefill:
            self.prefill()
        trainer = self

        class _Hook(BaseCallback):
            def _on_step(self) -> bool:
                trainer.decisions += cfg.n_envs
                trainer.ep_return += self.locals["rewards"] / cfg.reward_scale
                for i, d in enumerate(self.locals["dones"]):
                    if d:
                        ok = self.locals["infos"][i]["outcome"] == "success"
                        trainer.finished.append((float(trainer.ep_return[i]), int(ok)))
                        trainer.ep_return[i] = 0.0
                if trainer.decisions % cfg.eval_every < cfg.n_envs:
                    trainer._report()
                if trainer.decisions % cfg.checkpoint_every < cfg.n_envs:
                    trainer.save()
                return trainer.env_steps < total

        remaining = max(total - self.env_steps, 0) // cfg.wrapper.decision_steps
        self._t0 = time.perf_counter()
        self._d0 = self.decisions
        if remaining > 0:
            self.model.learn(remaining, callback=_Hook(), reset_num_timesteps=False)
        if self.decisions != self._d0:
            self._report()
        self.save()
        self.export_policy("policy")

    def _report(self) -> None:
        """A train.csv row for the decisions since the last one, then evaluation."""
        now = time.perf_counter()
        dt = now - self._t0
        self.wall += dt
        rate = (self.decisions - self._d0) * self.cfg.wrapper.decision_steps / max(dt, 1e-9)
        self._d0 = self.decisions
        fin, self.finished = self.finished, []
        logger = self.model.logger.name_to_value
        update = self.decisions // self.cfg.eval_every
        self.record_training(
            {
                "update": update,
                "step": self.env_steps,
                "wall_s": round(self.wall, 3),
                "episodes": len(fin),
                "mean_return": float(np.mean([f[0] for f in fin])) if fin else float("nan"),
                "success_rate": float(np.mean([f[1] for f in fin])) if fin else float("nan"),
                "actor_loss": float(logger.get("train/actor_loss", np.nan)),
                "critic_loss": float(logger.get("train/critic_loss", np.nan)),
                "steps_per_s": rate,
            }
        )
        self.periodic_evaluation(update)
        self._t0 = time.perf_counter()  # evaluation time is not training time


class _ScaleReward:
    """Multiplies the vector environment's rewards by ``scale`` (what TD3 learns from)."""

    def __new__(cls, venv: Any, scale: float) -> Any:
        from stable_baselines3.common.vec_env import VecEnvWrapper

        class ScaleReward(VecEnvWrapper):
            def reset(self):  # type: ignore[no-untyped-def]
                return self.venv.reset()

            def step_wait(self):  # type: ignore[no-untyped-def]
                obs, rew, done, info = self.venv.step_wait()
                return obs, rew * scale, done, info

        return ScaleReward(venv)


def _np_state_to_json(st: tuple[Any, ...]) -> dict[str, Any]:
    return {
        "name": st[0],
        "keys": [int(k) for k in st[1]],
        "pos": int(st[2]),
        "has_gauss": int(st[3]),
        "cached": float(st[4]),
    }


def _np_state_from_json(d: dict[str, Any]) -> tuple[Any, ...]:
    return (d["name"], np.array(d["keys"], dtype=np.uint32), d["pos"], d["has_gauss"], d["cached"])


__all__ = ["TRAINER", "TD3Config", "TD3Trainer", "default_config", "make_env"]


#: the trainer ``auvctl train capf-td3`` builds
TRAINER = TD3Trainer


def default_config(method: str) -> TD3Config:
    """``auvctl train capf-td3``'s configuration before ``--set``."""
    return TD3Config()
