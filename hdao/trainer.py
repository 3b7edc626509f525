"""The PPO trainer every learned method of the HDAO family shares (flat mode: the ``ppo``
baseline).  A CleanRL-style loop: collect a rollout from the batched environments, compute
GAE advantages, run clipped-surrogate epochs with separate actor and critic optimisers.

Resumable: a checkpoint (safe format) after every ``checkpoint_every`` updates holds the
networks, both optimisers, the observation statistics, the RNG states, the step counters
and a snapshot of every environment, so ``--resume`` continues exactly where it stopped.
Episode seeds come from ``episode_seed("train", seed, scenario, k)`` and evaluation from
``"train-eval"``: training never sees ``compare``'s episodes.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from auvctl.env.config import make_config
from auvctl.env.engine import OUTCOMES, SUCCESS, AUVAvoidCore
from auvctl.hdao.config import TrainConfig
from auvctl.hdao.networks import Critic, GaussianActor
from auvctl.model import AUVModel
from auvctl.seeds import episode_seed
from auvctl.training.checkpoint import (
    flatten_state,
    load_checkpoint,
    save_checkpoint,
    unflatten_state,
)

TRAIN_COLUMNS = (
    "update",
    "step",
    "wall_s",
    "episodes",
    "mean_return",
    "success_rate",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "steps_per_s",
)
EVAL_COLUMNS = (
    "update",
    "step",
    "wall_s",
    "scenario",
    "success_rate",
    "collision_rate",
    "mean_return",
    "episodes",
)


class RunningMeanStd:
    """Streaming mean and variance of observations (Chan et al. parallel update)."""

    def __init__(self, dim: int) -> None:
        self.mean = np.zeros(dim)
        self.var = np.ones(dim)
        self.count = 1e-4

    def update(self, x: np.ndarray) -> None:
        bm, bv, bc = x.mean(axis=0), x.var(axis=0), x.shape[0]
        delta = bm - self.mean
        tot = self.count + bc
        self.mean = self.mean + delta * bc / tot
        m2 = self.var * self.count + bv * bc + delta**2 * self.count * bc / tot
        self.var = m2 / tot
        self.count = tot

    def normalise(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / np.sqrt(self.var + 1e-8), -10.0, 10.0)


class Trainer:
    """Flat PPO on the batched environments of ``cfg.scenarios``; files go to ``out``."""

    def __init__(self, cfg: TrainConfig, out: Path, log: Callable[[str], None] = print) -> None:
        self.cfg, self.out, self.log = cfg, Path(out), log
        torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(cfg.seed)
        model = AUVModel()  # one symbolic model (and compiled step) for every batch
        self.cores = [
            AUVAvoidCore(make_config(sc, **cfg.env), n=cfg.envs_per_scenario, model=model)
            for sc in cfg.scenarios
        ]
        # evaluation batches are built once and replay the same train-eval seeds each time
        self.eval_cores = [
            AUVAvoidCore(make_config(sc, **cfg.env), n=cfg.eval_episodes, model=model)
            for sc in cfg.scenarios
        ]
        self.obs_dim = self.cores[0].obs_dim
        self.actor = GaussianActor(self.obs_dim, 3, cfg.actor_hidden, cfg.log_std_bounds)
        self.critic = Critic(self.obs_dim, cfg.critic_hidden)
        self.opt_a = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, eps=1e-5)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr_critic, eps=1e-5)
        self.rms = RunningMeanStd(self.obs_dim)
        self.rng = np.random.default_rng(cfg.seed)  # minibatch order
        self.episode_counter = {sc: 0 for sc in cfg.scenarios}
        self.ep_return = np.zeros(cfg.n_envs)
        self.step = 0
        self.update = 0
        self.wall = 0.0
        self.best_success = -1.0
        for j, core in enumerate(self.cores):
            for i in range(core.n):
                self._reset_slot(j, i)
            core.refresh()

    # ----------------------------------------------------------- episodes
    def _reset_slot(self, j: int, i: int) -> None:
        sc = self.cfg.scenarios[j]
        k = self.episode_counter[sc]
        self.episode_counter[sc] = k + 1
        self.cores[j].reset_env(i, episode_seed("train", self.cfg.seed, sc, k))
        self.ep_return[j * self.cfg.envs_per_scenario + i] = 0.0

    def _raw_obs(self) -> np.ndarray:
        return np.concatenate([c.observe() for c in self.cores]).astype(np.float64)

    # ------------------------------------------------------------ rollout
    def collect(self) -> dict[str, Any]:
        cfg = self.cfg
        n, t_len, e = cfg.n_envs, cfg.steps_per_env, cfg.envs_per_scenario
        obs_buf = np.zeros((t_len, n, self.obs_dim), np.float32)
        act_buf = np.zeros((t_len, n, 3), np.float32)
        logp_buf = np.zeros((t_len, n), np.float32)
        rew_buf = np.zeros((t_len, n), np.float32)
        done_buf = np.zeros((t_len, n), np.float32)
        val_buf = np.zeros((t_len, n), np.float32)
        finished: list[tuple[float, int]] = []
        raw = self._raw_obs()
        for t in range(t_len):
            self.rms.update(raw)
            obs = self.rms.normalise(raw).astype(np.float32)
            with torch.no_grad():
                ot = torch.from_numpy(obs)
                mean, log_std = self.actor(ot)
                a = mean + torch.exp(log_std) * torch.randn_like(mean)
                logp = GaussianActor.log_prob(mean, log_std, a)
                v = self.critic(ot)
            a_np = a.numpy().astype(np.float64)
            rewards = np.zeros(n)
            dones = np.zeros(n, bool)
            boot = np.zeros(n)
            for j, core in enumerate(self.cores):
                r, term, trunc = core.step(a_np[j * e : (j + 1) * e])
                rewards[j * e : (j + 1) * e] = r
                d = term | trunc
                if d.any():
                    final = self.rms.normalise(core.observe().astype(np.float64))
                    with torch.no_grad():
                        vf = self.critic(torch.from_numpy(final.astype(np.float32))).numpy()
                    for i in np.flatnonzero(d):
                        g = j * e + i
                        self.ep_return[g] += r[i]
                        finished.append((float(self.ep_return[g]), int(core.outcome[i] == SUCCESS)))
                        if trunc[i] and not term[i]:
                            boot[g] = vf[i]  # time limit: bootstrap, not a terminal state
                        self._reset_slot(j, int(i))
                    core.refresh()
                dones[j * e : (j + 1) * e] = d
            self.ep_return += np.where(dones, 0.0, rewards)
            obs_buf[t], act_buf[t], logp_buf[t], val_buf[t] = obs, a.numpy(), logp.numpy(), v
            rew_buf[t] = cfg.reward_scale * rewards + cfg.gamma * boot
            done_buf[t] = dones
            raw = self._raw_obs()
            self.step += n
        self.rms.update(raw)
        with torch.no_grad():
            last_v = self.critic(
                torch.from_numpy(self.rms.normalise(raw).astype(np.float32))
            ).numpy()
        adv = np.zeros_like(rew_buf)
        gae = np.zeros(n, np.float32)
        for t in reversed(range(t_len)):
            nv = last_v if t == t_len - 1 else val_buf[t + 1]
            nonterm = 1.0 - done_buf[t]
            delta = rew_buf[t] + cfg.gamma * nv * nonterm - val_buf[t]
            gae = delta + cfg.gamma * cfg.gae_lambda * nonterm * gae
            adv[t] = gae
        return {
            "obs": obs_buf.reshape(-1, self.obs_dim),
            "act": act_buf.reshape(-1, 3),
            "logp": logp_buf.ravel(),
            "adv": adv.ravel(),
            "ret": (adv + val_buf).ravel(),
            "finished": finished,
        }

    # ------------------------------------------------------------- update
    def learn(self, batch: dict[str, Any]) -> dict[str, float]:
        cfg = self.cfg
        obs = torch.from_numpy(batch["obs"])
        act = torch.from_numpy(batch["act"])
        old_logp = torch.from_numpy(batch["logp"])
        adv_all = torch.from_numpy(batch["adv"])
        ret = torch.from_numpy(batch["ret"])
        size = obs.shape[0]
        stats = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "approx_kl": 0.0}
        n_mb = 0
        for _ in range(cfg.epochs):
            order = self.rng.permutation(size)
            for start in range(0, size, cfg.batch_size):
                mb = torch.from_numpy(order[start : start + cfg.batch_size])
                mean, log_std = self.actor(obs[mb])
                logp = GaussianActor.log_prob(mean, log_std, act[mb])
                ratio = torch.exp(logp - old_logp[mb])
                adv = adv_all[mb]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg = -torch.min(ratio * adv, torch.clamp(ratio, 1 - cfg.clip, 1 + cfg.clip) * adv)
                ent = GaussianActor.entropy(log_std).mean()
                loss_a = pg.mean() - cfg.ent_coef * ent
                self.opt_a.zero_grad()
                loss_a.backward()
                torch.nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.max_grad_norm)
                self.opt_a.step()
                loss_v = 0.5 * ((self.critic(obs[mb]) - ret[mb]) ** 2).mean()
                self.opt_c.zero_grad()
                loss_v.backward()
                torch.nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
                self.opt_c.step()
                with torch.no_grad():
                    kl = ((ratio - 1) - torch.log(ratio)).mean()
                stats["policy_loss"] += pg.mean().item()
                stats["value_loss"] += loss_v.item()
                stats["entropy"] += ent.item()
                stats["approx_kl"] += kl.item()
                n_mb += 1
        return {k: v / max(n_mb, 1) for k, v in stats.items()}

    # --------------------------------------------------------- evaluation
    def evaluate(self) -> list[dict[str, Any]]:
        """Deterministic policy on the first ``eval_episodes`` "train-eval" seeds."""
        cfg = self.cfg
        rows = []
        for sc, core in zip(cfg.scenarios, self.eval_cores, strict=True):
            for i in range(core.n):
                core.reset_env(i, episode_seed("train-eval", 0, sc, i))
            core.refresh()
            done = np.zeros(core.n, bool)
            outcome = np.zeros(core.n, np.int64)
            ret = np.zeros(core.n)
            while not done.all():
                obs = self.rms.normalise(core.observe().astype(np.float64)).astype(np.float32)
                with torch.no_grad():
                    a = self.actor(torch.from_numpy(obs))[0].numpy().astype(np.float64)
                r, term, trunc = core.step(a)
                ret += np.where(done, 0.0, r)
                newly = (term | trunc) & ~done
                outcome[newly] = core.outcome[newly]
                done |= newly
            rows.append(
                {
                    "scenario": sc,
                    "success_rate": float(np.mean(outcome == SUCCESS)),
                    "collision_rate": float(np.mean(outcome == OUTCOMES.index("collision"))),
                    "mean_return": float(ret.mean()),
                    "episodes": core.n,
                }
            )
        return rows

    # --------------------------------------------------------- checkpoints
    def state(self) -> tuple[dict[str, Any], dict[str, Any]]:
        tensors: dict[str, Any] = {}
        for k, v in self.actor.state_dict().items():
            tensors[f"actor.{k}"] = v
        for k, v in self.critic.state_dict().items():
            tensors[f"critic.{k}"] = v
        meta: dict[str, Any] = {
            "config": self.cfg.as_dict(),
            "obs_dim": self.obs_dim,
            "observation_space": {"low": -10.0, "high": 10.0, "shape": [self.obs_dim]},
            "action_space": {"low": -1.0, "high": 1.0, "shape": [3]},
            "opt_actor": flatten_state(self.opt_a.state_dict(), "opt_actor", tensors),
            "opt_critic": flatten_state(self.opt_c.state_dict(), "opt_critic", tensors),
            "step": self.step,
            "update": self.update,
            "wall_s": self.wall,
            "episode_counter": self.episode_counter,
            "best_success": self.best_success,
            "rng": self.rng.bit_generator.state,
            "rms_count": self.rms.count,
        }
        tensors["rms.mean"], tensors["rms.var"] = self.rms.mean, self.rms.var
        tensors["torch_rng"] = torch.get_rng_state()
        tensors["ep_return"] = self.ep_return
        for j, core in enumerate(self.cores):
            for k, v in core.snapshot().items():
                tensors[f"env{j}.{k}"] = v
        return tensors, meta

    def save(self, name: str = "checkpoint") -> Path:
        tensors, meta = self.state()
        return save_checkpoint(self.out / name, tensors, meta)

    def load(self, name: str = "checkpoint") -> None:
        tensors, side = load_checkpoint(self.out / name)
        meta = side["meta"]
        if TrainConfig.from_dict(meta["config"]) != self.cfg:
            raise ValueError(
                f"{self.out} was trained with another configuration; use another --out"
            )
        torch_t = {k: torch.from_numpy(np.array(v)) for k, v in tensors.items()}
        self.actor.load_state_dict({k[6:]: v for k, v in torch_t.items() if k.startswith("actor.")})
        self.critic.load_state_dict(
            {k[7:]: v for k, v in torch_t.items() if k.startswith("critic.")}
        )
        self.opt_a.load_state_dict(unflatten_state(meta["opt_actor"], tensors, as_torch=True))
        self.opt_c.load_state_dict(unflatten_state(meta["opt_critic"], tensors, as_torch=True))
        self.rms.mean, self.rms.var = np.array(tensors["rms.mean"]), np.array(tensors["rms.var"])
        self.rms.count = float(meta["rms_count"])
        torch.set_rng_state(torch_t["torch_rng"])
        self.rng.bit_generator.state = meta["rng"]
        self.step, self.update, self.wall = (
            int(meta["step"]),
            int(meta["update"]),
            float(meta["wall_s"]),
        )
        self.episode_counter = dict(meta["episode_counter"])
        self.best_success = float(meta["best_success"])
        self.ep_return = np.array(tensors["ep_return"])
        for j, core in enumerate(self.cores):
            pre = f"env{j}."
            core.restore({k[len(pre) :]: v for k, v in tensors.items() if k.startswith(pre)})

    def export_policy(self, name: str) -> Path:
        """Actor weights and observation statistics only: what a controller needs."""
        tensors = {f"actor.{k}": v for k, v in self.actor.state_dict().items()}
        tensors["rms.mean"], tensors["rms.var"] = self.rms.mean, self.rms.var
        meta = {
            "config": self.cfg.as_dict(),
            "obs_dim": self.obs_dim,
            "step": self.step,
            "update": self.update,
            "kind": "policy",
        }
        return save_checkpoint(self.out / name, tensors, meta)

    # ----------------------------------------------------------------- run
    def _append(self, name: str, columns: tuple[str, ...], row: dict[str, Any]) -> None:
        path = self.out / name
        new = not path.exists()
        with path.open("a", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            if new:
                w.writerow(columns)
            w.writerow([row[c] for c in columns])

    def train(self, total_steps: int | None = None) -> None:
        """Train until ``total_steps`` environment steps (default: the configuration's)."""
        total = total_steps or self.cfg.total_steps
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "config.json").write_text(json.dumps(self.cfg.as_dict(), indent=1) + "\n")
        while self.step < total:
            t0 = time.perf_counter()
            batch = self.collect()
            stats = self.learn(batch)
            self.update += 1
            dt = time.perf_counter() - t0
            self.wall += dt
            fin = batch["finished"]
            self._append(
                "train.csv",
                TRAIN_COLUMNS,
                {
                    "update": self.update,
                    "step": self.step,
                    "wall_s": round(self.wall, 3),
                    "episodes": len(fin),
                    "mean_return": float(np.mean([f[0] for f in fin])) if fin else float("nan"),
                    "success_rate": float(np.mean([f[1] for f in fin])) if fin else float("nan"),
                    **stats,
                    "steps_per_s": self.cfg.steps_per_env * self.cfg.n_envs / dt,
                },
            )
            if self.update % self.cfg.eval_every == 0 or self.step >= total:
                rows = self.evaluate()
                for r in rows:
                    self._append(
                        "eval.csv",
                        EVAL_COLUMNS,
                        {
                            "update": self.update,
                            "step": self.step,
                            "wall_s": round(self.wall, 3),
                            **r,
                        },
                    )
                mean_success = float(np.mean([r["success_rate"] for r in rows]))
                self.log(
                    f"update {self.update}, step {self.step}: eval success "
                    + ", ".join(f"{r['scenario']} {100 * r['success_rate']:.0f} %" for r in rows)
                )
                if mean_success > self.best_success:  # chosen on train-eval seeds only
                    self.best_success = mean_success
                    self.export_policy("best_policy")
            if self.update % self.cfg.checkpoint_every == 0 or self.step >= total:
                self.save()
        self.export_policy("policy")
