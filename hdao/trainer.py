"""The PPO trainer every learned method of the HDAO family shares (flat mode: the ``ppo``
baseline).  A CleanRL-style loop: :meth:`PPOTrainer.collect` fills a rollout from the
batched environments, :meth:`PPOTrainer.learn` runs clipped-surrogate epochs
(:mod:`auvctl.training.ppo`) for the low level and, for HDAO, the high level.

The pieces: :class:`~auvctl.hdao.agent.HDAOAgent` (networks, observation statistics, the
hierarchy's decision logic), :class:`~auvctl.training.buffers.RolloutBuffer` (decisions)
and :class:`~auvctl.training.buffers.MacroBuffer` (the high level's macro steps);
checkpoints, curves, evaluation and export come from
:class:`~auvctl.training.base.TrainerBase`.

Resumable bit-exactly: the checkpoint holds the networks, both optimisers, the observation
statistics, the RNG states, the step counters and a snapshot of every environment.
Episode seeds come from ``episode_seed("train", seed, scenario, k)`` and evaluation from
``"train-eval"``: training never plays ``compare``'s episodes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from auvctl.env.config import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.env.layout import COLLISION, REWARD_TERMS, SUCCESS
from auvctl.hdao.agent import CONTEXT_DIM, HDAOAgent
from auvctl.hdao.config import TrainConfig, training_scenario
from auvctl.hdao.hierarchy import HierState, low_level_reward, right_mode
from auvctl.hdao.networks import GaussianActor, HighLevelActor
from auvctl.model import AUVModel
from auvctl.seeds import episode_seed
from auvctl.training.base import TrainerBase
from auvctl.training.buffers import MacroBuffer, RolloutBuffer
from auvctl.training.checkpoint import flatten_state, unflatten_state
from auvctl.training.ppo import PPOSettings, ppo_epochs, surrogate

__all__ = ["CONTEXT_DIM", "PPOTrainer", "StepResult", "Trainer"]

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


#: rows of each minibatch the CAPS terms are estimated on (an unbiased estimate of the same
#: mean; with the family's 1024-row minibatches a quarter of them, which takes the
#: regulariser's two extra actor passes from 2 x to 0.5 x a minibatch's cost)
CAPS_ROWS = 256


@dataclass
class StepResult:
    """One decision held for ``action_repeat`` environment steps, per environment."""

    reward: np.ndarray  # summed environment reward
    terminated: np.ndarray
    truncated: np.ndarray
    x: np.ndarray  # (N, 12) vehicle state where the episode ended, or after the last step
    obs: np.ndarray  # (N, obs_dim) raw observation at the same step
    terms: dict[str, np.ndarray]  # summed reward terms (REWARD_TERMS)
    outcome: np.ndarray  # outcome codes at the same step
    fin_change: np.ndarray  # |d rudder| + |d stern| (rad) summed; zeros unless penalised

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated


class PPOTrainer(TrainerBase):
    """PPO on the batched environments of ``cfg.scenarios``; files go to ``out``.

    Flat mode (``cfg.hierarchical`` False): one actor-critic pair on the environment's
    observation and reward: the ``ppo`` baseline.  Hierarchical mode (HDAO): a high-level
    pair chooses a subgoal and a mode every ``cfg.macro_steps`` steps (or earlier when the
    subgoal is reached) and learns from SMDP advantages; the low-level pair sees the
    observation plus the remaining subgoal and the mode, and learns from the mode's reward.
    """

    config_cls = TrainConfig
    train_columns = TRAIN_COLUMNS

    def __init__(self, cfg: TrainConfig, out: Path, log: Callable[[str], None] = print) -> None:
        super().__init__(cfg, out, log)
        torch.manual_seed(cfg.seed)
        model = AUVModel()  # one symbolic model (and compiled step) for every batch
        self.cores = [  # training episodes: with the domain randomisation, if any
            AUVAvoidCore(
                make_config(training_scenario(cfg, sc), **cfg.env),
                n=cfg.envs_per_scenario,
                model=model,
            )
            for sc in cfg.scenarios
        ]
        # evaluation batches are built once and replay the same train-eval seeds each time
        self.eval_cores = [
            AUVAvoidCore(make_config(sc, **cfg.env), n=cfg.eval_episodes, model=model)
            for sc in cfg.scenarios
        ]
        self.hier = cfg.hierarchical
        self.agent = HDAOAgent(cfg, self.cores[0].obs_dim)
        self.rng = np.random.default_rng(cfg.seed)  # minibatch order
        self.episode_counter = {sc: 0 for sc in cfg.scenarios}
        self.ep_return = np.zeros(cfg.n_envs)
        self.step = 0
        self.update = 0
        for j, core in enumerate(self.cores):
            for i in range(core.n):
                self._reset_slot(j, i)
            core.refresh()

    @property
    def env_steps(self) -> int:
        return self.step

    @property
    def obs_dim(self) -> int:
        return self.agent.obs_dim

    # ----------------------------------------------------------- episodes
    def _reset_slot(self, j: int, i: int) -> None:
        sc = self.cfg.scenarios[j]
        k = self.episode_counter[sc]
        self.episode_counter[sc] = k + 1
        self.cores[j].reset_env(i, episode_seed("train", self.cfg.seed, sc, k))
        self.ep_return[j * self.cfg.envs_per_scenario + i] = 0.0

    def _raw_obs(self) -> np.ndarray:
        return np.concatenate([c.observe() for c in self.cores]).astype(np.float64)

    def _states(self) -> np.ndarray:
        return np.concatenate([c.sim.x for c in self.cores])

    def hold(self, cores: list[AUVAvoidCore], a: np.ndarray) -> StepResult:
        """Hold action ``a`` (N, 3) for ``action_repeat`` environment steps on every core.

        Slots whose episode ended keep being stepped but nothing of theirs counts; their
        state, observation and outcome are those of the step where the episode ended.
        """
        n = sum(c.n for c in cores)
        res = StepResult(
            np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), np.zeros((n, 12)),
            np.zeros((n, self.obs_dim)), {k: np.zeros(n) for k in REWARD_TERMS},
            np.zeros(n, np.int64), np.zeros(n),
        )  # fmt: skip
        track_fins = self.cfg.lambda_fin_rate > 0.0  # only the penalty needs them
        for _ in range(self.cfg.action_repeat):
            lo = 0
            for core in cores:
                sl = slice(lo, lo + core.n)
                lo += core.n
                live = ~(res.terminated[sl] | res.truncated[sl])
                if not live.any():
                    continue
                fins = core.sim.u[:, 1:3].copy() if track_fins else None
                r, te, tr = core.step(a[sl])
                res.reward[sl] += np.where(live, r, 0.0)
                if fins is not None:
                    moved = np.abs(core.sim.u[:, 1:3] - fins).sum(axis=1)
                    res.fin_change[sl] += np.where(live, moved, 0.0)
                for k, val in core.terms.items():
                    res.terms[k][sl] += np.where(live, val, 0.0)
                res.terminated[sl] |= te & live
                res.truncated[sl] |= tr & live
                res.x[sl][live] = core.sim.x[live]
                res.obs[sl][live] = core.observe()[live]
                res.outcome[sl][live] = core.outcome[live]
            if res.done.all():
                break
        return res

    # ------------------------------------------------------------ rollout
    def collect(self) -> dict[str, Any]:
        """One rollout of ``steps_per_env`` decisions in every environment; the batch for
        :meth:`learn` (``high``: HDAO's macro steps) and the episodes that finished."""
        cfg, ag = self.cfg, self.agent
        n = cfg.n_envs
        buf = RolloutBuffer(cfg.steps_per_env, n, ag.low_in, 3)
        macro = MacroBuffer(n, self.obs_dim, 3) if self.hier else None
        hs = HierState.new(n)  # every rollout starts fresh macro steps
        finished: list[tuple[float, int]] = []
        x_all, raw = self._states(), self._raw_obs()
        for t in range(cfg.steps_per_env):
            self.agent.rms.update(raw)
            obs = self.agent.rms.normalise(raw).astype(np.float32)
            if macro is not None and hs.need.any():
                self._begin_macro_steps(obs, x_all, hs, macro)
            x_in = ag.low_input(obs, hs, x_all)
            low = ag.sample_low(x_in)
            res = self.hold(self.cores, low.action.numpy().astype(np.float64))
            done = res.done
            r_low, macro_end = self._low_reward(res, hs, low.entropy, macro)
            # bootstraps: time limits (both levels) and subgoal switches (low level)
            boot = np.zeros(n)
            cut = (res.truncated & ~res.terminated) | (macro_end & ~done)
            if cut.any() or macro_end.any():
                obs_n = self.agent.rms.normalise(res.obs).astype(np.float32)
                boot[cut] = ag.value(ag.low_input(obs_n, hs, res.x))[cut]
                if macro is not None and macro_end.any():
                    idx = np.flatnonzero(macro_end)
                    vh_next = ag.value_high(obs_n)
                    macro.close(
                        idx, vh_next[idx], res.terminated[idx], ~done[idx], cfg.reward_scale
                    )
                    hs.need[idx] = True
            reward = cfg.reward_scale * r_low + cfg.gamma * boot
            buf.add(
                t, x_in, low.action.numpy(), low.logp.numpy(), low.value, reward, done | macro_end
            )
            self._end_episodes(res, finished)
            if self.hier:  # vehicle states for the subgoal bookkeeping
                x_all = self._states()
            raw = self._raw_obs()
            self.step += n * cfg.action_repeat
        self.agent.rms.update(raw)
        obs = self.agent.rms.normalise(raw).astype(np.float32)
        batch: dict[str, Any] = buf.batch(ag.value(ag.low_input(obs, hs, x_all)), cfg.gamma,
                                          cfg.gae_lambda)  # fmt: skip
        batch["finished"] = finished
        batch["next"] = buf.next_index()
        if macro is not None:  # the macro steps still open are closed as truncated
            idx = np.flatnonzero(~hs.need)
            if len(idx):
                zero = np.zeros(len(idx))
                macro.close(idx, ag.value_high(obs[idx]), zero, zero, cfg.reward_scale)
            batch["high"] = macro.batch(cfg.gae_lambda)
        return batch

    def _begin_macro_steps(
        self, obs: np.ndarray, x_all: np.ndarray, hs: HierState, macro: MacroBuffer
    ) -> None:
        """The high level draws a subgoal and a mode where a macro step begins; R_root
        (+r_root for the mode the risk calls for, else -r_root) is earned at once."""
        cfg = self.cfg
        idx = np.flatnonzero(hs.need)
        hi = self.agent.sample_high(obs[idx])
        risk = np.concatenate([c.risk_max for c in self.cores])[idx]
        goals = np.concatenate([c.goal for c in self.cores])
        right = right_mode(risk, *cfg.mode_risk)
        raw_g = hi.g.astype(np.float64)
        self.agent.set_subgoals(hs, idx, x_all[idx][:, :3], goals[idx], raw_g, hi.mode)
        r_root = np.where(hi.mode == right, cfg.r_root, -cfg.r_root)
        macro.open(idx, obs[idx], hi.g, hi.mode, hi.logp, hi.value, hi.mode_entropy, r_root)

    def _low_reward(
        self, res: StepResult, hs: HierState, h_low: np.ndarray, macro: MacroBuffer | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The low level's reward of one decision and where macro steps end; for HDAO the
        high level's reward goes into the open macro steps.  Curiosity: R_aug = (1 -
        lambda) R + lambda R_bonus, with the policies' entropies as the bonus."""
        cfg, lam = self.cfg, self.cfg.curiosity
        if macro is not None:
            macro_over, d_sub = self.agent.advance(hs, res.x[:, :3])
            tgt = hs.target
            bearing = np.arctan2(tgt[:, 1] - res.x[:, 1], tgt[:, 0] - res.x[:, 0])
            herr = (bearing - res.x[:, 5] + np.pi) % (2 * np.pi) - np.pi
            r_low = low_level_reward(
                res.terms, hs.mode, d_sub, herr, cfg.lambda_subgoal, cfg.lambda_subgoal_heading
            )
            bonus = h_low + macro.entropy
        else:
            r_low, bonus = res.reward, h_low
        if cfg.lambda_fin_rate > 0.0:  # smooth fins: - lambda |d rudder| + |d stern|
            r_low = r_low - cfg.lambda_fin_rate * res.fin_change
        if lam > 0.0:
            r_low = (1.0 - lam) * r_low + lam * bonus
        if macro is None:
            return r_low, np.zeros(cfg.n_envs, bool)
        macro.accumulate((1.0 - lam) * res.reward + lam * bonus if lam > 0.0 else res.reward,
                         cfg.gamma)  # fmt: skip
        return r_low, macro_over | res.done

    def _end_episodes(self, res: StepResult, finished: list[tuple[float, int]]) -> None:
        """Log (return, success) of the episodes that ended and start new ones."""
        e = self.cfg.envs_per_scenario
        done = res.done
        self.ep_return += res.reward
        for g in np.flatnonzero(done):
            finished.append((float(self.ep_return[g]), int(res.outcome[g] == SUCCESS)))
            j, i = divmod(int(g), e)
            self._reset_slot(j, i)
        if done.any():
            for j, core in enumerate(self.cores):
                if done[j * e : (j + 1) * e].any():
                    core.refresh()

    # ------------------------------------------------------------- update
    def learn(self, batch: dict[str, Any]) -> dict[str, float]:
        """PPO epochs on the low level, then (HDAO) on the high level's macro steps."""
        cfg, ag = self.cfg, self.agent
        s = PPOSettings(cfg.epochs, cfg.batch_size, cfg.clip, cfg.ent_coef, cfg.max_grad_norm)
        b = {k: torch.from_numpy(batch[k]) for k in ("obs", "act", "logp", "adv", "ret")}

        nxt = torch.from_numpy(batch["next"])

        def low_policy(mb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            mean, log_std, caps = self._low_forward(b["obs"], nxt, mb)
            logp = GaussianActor.log_prob(mean, log_std, b["act"][mb])
            pg, kl = surrogate(logp, b["logp"][mb], b["adv"][mb], cfg.clip)
            return pg + caps, GaussianActor.entropy(log_std).mean(), kl

        def low_value(mb: torch.Tensor) -> torch.Tensor:
            return 0.5 * ((ag.critic(b["obs"][mb]) - b["ret"][mb]) ** 2).mean()

        size = b["obs"].shape[0]
        stats = ppo_epochs(size, low_policy, low_value, ag.actor, ag.critic, ag.opt_a, ag.opt_c,
                           s, self.rng)  # fmt: skip
        if not self.hier or not len(batch["high"]["obs"]):
            return stats
        hb = {k: torch.from_numpy(v) for k, v in batch["high"].items()}

        def high_policy(mb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            gm, gls, logits = ag.actor_h(hb["obs"][mb])
            logp = GaussianActor.log_prob(gm, gls, hb["g"][mb])
            logp = logp + HighLevelActor.mode_log_prob(logits, hb["mode"][mb])
            pg, kl = surrogate(logp, hb["logp"][mb], hb["adv"][mb], cfg.clip)
            ent = GaussianActor.entropy(gls) + HighLevelActor.mode_entropy(logits)
            return pg, ent.mean(), kl

        def high_value(mb: torch.Tensor) -> torch.Tensor:
            return 0.5 * ((ag.critic_h(hb["obs"][mb]) - hb["ret"][mb]) ** 2).mean()

        hs = ppo_epochs(len(hb["obs"]), high_policy, high_value, ag.actor_h, ag.critic_h,
                        ag.opt_ah, ag.opt_ch, s, self.rng)  # fmt: skip
        stats.update({f"high_{k}": v for k, v in hs.items()})
        return stats

    def _low_forward(
        self, obs: torch.Tensor, nxt: torch.Tensor, mb: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The low level's (mean, log_std) on minibatch ``mb`` and its CAPS loss (Mysore et
        al. 2021), which is 0 without CAPS: temporal, to the same environment's next decision;
        spatial, to a perturbed input.  The CAPS terms are estimated on the minibatch's first
        :data:`CAPS_ROWS` rows (a uniform sample: minibatches are random), and everything
        goes through the actor in one pass."""
        cfg, x = self.cfg, obs[mb]
        sub = mb[:CAPS_ROWS]
        ok = nxt[sub] >= 0 if cfg.caps_temporal > 0.0 else torch.zeros(len(sub), dtype=torch.bool)
        parts = [x, obs[nxt[sub][ok]]]
        if cfg.caps_spatial > 0.0:
            xs = obs[sub]
            parts.append(xs + cfg.caps_sigma * torch.randn_like(xs))
        means, log_std = self.agent.actor(torch.cat(parts))
        n, k = len(x), len(x) + int(ok.sum())
        mean, loss = means[:n], torch.zeros(())
        ms = mean[: len(sub)]
        if k > n:
            loss = loss + cfg.caps_temporal * (ms[ok] - means[n:k]).norm(dim=-1).mean()
        if cfg.caps_spatial > 0.0:
            loss = loss + cfg.caps_spatial * (ms - means[k:]).norm(dim=-1).mean()
        return mean, log_std[:n], loss

    # --------------------------------------------------------- evaluation
    def evaluate(self) -> list[dict[str, Any]]:
        """Deterministic policy on the first ``eval_episodes`` "train-eval" seeds."""
        rows = []
        for sc, core in zip(self.cfg.scenarios, self.eval_cores, strict=True):
            for i in range(core.n):
                core.reset_env(i, episode_seed("train-eval", 0, sc, i))
            core.refresh()
            done = np.zeros(core.n, bool)
            outcome = np.zeros(core.n, np.int64)
            ret = np.zeros(core.n)
            st = HierState.new(core.n)
            while not done.all():
                a = self.agent.act_deterministic(core.observe(), core.sim.x, core.goal, st)
                res = self.hold([core], a)
                if self.hier:
                    over, _ = self.agent.advance(st, core.sim.x[:, :3])
                    st.need |= over
                ret += np.where(done, 0.0, res.reward)
                newly = res.done & ~done
                outcome[newly] = res.outcome[newly]
                done |= newly
            rows.append(
                {
                    "scenario": sc,
                    "success_rate": float(np.mean(outcome == SUCCESS)),
                    "collision_rate": float(np.mean(outcome == COLLISION)),
                    "mean_return": float(ret.mean()),
                    "episodes": core.n,
                }
            )
        return rows

    # --------------------------------------------------------- checkpoints
    def training_state(self) -> tuple[dict[str, Any], dict[str, Any]]:
        tensors: dict[str, Any] = {}
        for name, mod in self.agent.modules().items():
            for k, v in mod.state_dict().items():
                tensors[f"{name}.{k}"] = v
        meta: dict[str, Any] = {
            "observation_space": {"low": -10.0, "high": 10.0, "shape": [self.obs_dim]},
            "action_space": {"low": -1.0, "high": 1.0, "shape": [3]},
            "step": self.step,
            "update": self.update,
            "episode_counter": self.episode_counter,
            "rng": self.rng.bit_generator.state,
            "rms_count": self.agent.rms.count,
        }
        for name, opt in self.agent.optimisers().items():
            meta[name] = flatten_state(opt.state_dict(), name, tensors)
        tensors["rms.mean"], tensors["rms.var"] = self.agent.rms.mean, self.agent.rms.var
        tensors["torch_rng"] = torch.get_rng_state()
        tensors["ep_return"] = self.ep_return
        for j, core in enumerate(self.cores):
            for k, v in core.snapshot().items():
                tensors[f"env{j}.{k}"] = v
        return tensors, meta

    def restore_training_state(self, tensors: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        torch_t = {k: torch.from_numpy(np.array(v)) for k, v in tensors.items()}
        for name, mod in self.agent.modules().items():
            pre = name + "."
            mod.load_state_dict({k[len(pre) :]: v for k, v in torch_t.items() if k.startswith(pre)})
        for name, opt in self.agent.optimisers().items():
            opt.load_state_dict(unflatten_state(meta[name], tensors, as_torch=True))
        rms = self.agent.rms
        rms.mean, rms.var = np.array(tensors["rms.mean"]), np.array(tensors["rms.var"])
        rms.count = float(meta["rms_count"])
        torch.set_rng_state(torch_t["torch_rng"])
        self.rng.bit_generator.state = meta["rng"]
        self.step, self.update = int(meta["step"]), int(meta["update"])
        self.episode_counter = dict(meta["episode_counter"])
        self.ep_return = np.array(tensors["ep_return"])
        for j, core in enumerate(self.cores):
            pre = f"env{j}."
            core.restore({k[len(pre) :]: v for k, v in tensors.items() if k.startswith(pre)})

    def policy_tensors(self) -> dict[str, Any]:
        """Actor weights and observation statistics only: what a controller needs."""
        tensors = {f"actor.{k}": v for k, v in self.agent.actor.state_dict().items()}
        if self.hier:
            tensors.update({f"actor_h.{k}": v for k, v in self.agent.actor_h.state_dict().items()})
        tensors["rms.mean"], tensors["rms.var"] = self.agent.rms.mean, self.agent.rms.var
        return tensors

    def policy_meta(self) -> dict[str, Any]:
        return {"update": self.update}

    # ----------------------------------------------------------------- run
    def train(self, total_steps: int | None = None) -> None:
        """Train until ``total_steps`` environment steps (default: the configuration's)."""
        cfg = self.cfg
        total = total_steps or cfg.total_steps
        self.begin(total)
        while self.step < total:
            t0 = time.perf_counter()
            batch = self.collect()
            stats = self.learn(batch)
            self.update += 1
            dt = time.perf_counter() - t0
            self.wall += dt
            fin = batch["finished"]
            self.record_training(
                {
                    "update": self.update,
                    "step": self.step,
                    "wall_s": round(self.wall, 3),
                    "episodes": len(fin),
                    "mean_return": float(np.mean([f[0] for f in fin])) if fin else float("nan"),
                    "success_rate": float(np.mean([f[1] for f in fin])) if fin else float("nan"),
                    **stats,
                    "steps_per_s": cfg.steps_per_env * cfg.n_envs * cfg.action_repeat / dt,
                }
            )
            if self.update % cfg.eval_every == 0 or self.step >= total:
                self.periodic_evaluation(self.update)
            if self.update % cfg.checkpoint_every == 0 or self.step >= total:
                self.save()
        self.export_policy("policy")


#: the name earlier code and tests use
Trainer = PPOTrainer
