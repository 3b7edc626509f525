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

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from auvctl.env.config import make_config
from auvctl.env.engine import OUTCOMES, REWARD_TERMS, SUCCESS, AUVAvoidCore
from auvctl.hdao.config import TrainConfig
from auvctl.hdao.hierarchy import (
    MODES,
    low_level_reward,
    right_mode,
    smdp_gae,
    subgoal_context,
    subgoal_target,
)
from auvctl.hdao.networks import Critic, GaussianActor, HighLevelActor
from auvctl.model import AUVModel
from auvctl.seeds import episode_seed
from auvctl.training.checkpoint import (
    flatten_state,
    load_checkpoint,
    save_checkpoint,
    unflatten_state,
)
from auvctl.training.runlog import EVAL_COLUMNS, append_row, resume_identity

#: low-level context of HDAO: remaining subgoal (3) and one-hot mode (3)
CONTEXT_DIM = 3 + len(MODES)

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
    """PPO on the batched environments of ``cfg.scenarios``; files go to ``out``.

    Flat mode (``cfg.hierarchical`` False): one actor-critic pair on the environment's
    observation and reward: the ``ppo`` baseline.  Hierarchical mode (HDAO): a high-level
    pair chooses a subgoal and a mode every ``cfg.macro_steps`` steps (or earlier when the
    subgoal is reached) and learns from SMDP advantages; the low-level pair sees the
    observation plus the remaining subgoal and the mode, and learns from the mode's reward.
    """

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
        self.hier = cfg.hierarchical
        self.ctx_dim = CONTEXT_DIM if self.hier else 0
        self.scale = np.asarray(cfg.subgoal_scale, dtype=np.float64)
        low_in = self.obs_dim + self.ctx_dim
        self.actor = GaussianActor(
            low_in, 3, cfg.actor_hidden, cfg.log_std_bounds, cfg.log_std_init
        )
        self.critic = Critic(low_in, cfg.critic_hidden)
        self.opt_a = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, eps=1e-5)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr_critic, eps=1e-5)
        if self.hier:
            self.actor_h = HighLevelActor(
                self.obs_dim,
                3,
                len(MODES),
                cfg.high_actor_hidden,
                cfg.log_std_bounds,
                cfg.log_std_init,
            )
            self.critic_h = Critic(self.obs_dim, cfg.high_critic_hidden)
            self.opt_ah = torch.optim.Adam(
                self.actor_h.parameters(), lr=cfg.lr_high_actor, eps=1e-5
            )
            self.opt_ch = torch.optim.Adam(
                self.critic_h.parameters(), lr=cfg.lr_high_critic, eps=1e-5
            )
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

    @property
    def env_steps(self) -> int:
        """Environment (0.1 s) steps so far, over all environments."""
        return self.step

    # ----------------------------------------------------------- episodes
    def _reset_slot(self, j: int, i: int) -> None:
        sc = self.cfg.scenarios[j]
        k = self.episode_counter[sc]
        self.episode_counter[sc] = k + 1
        self.cores[j].reset_env(i, episode_seed("train", self.cfg.seed, sc, k))
        self.ep_return[j * self.cfg.envs_per_scenario + i] = 0.0

    def _raw_obs(self) -> np.ndarray:
        return np.concatenate([c.observe() for c in self.cores]).astype(np.float64)

    def _context(self, target: np.ndarray, x: np.ndarray, mode: np.ndarray) -> np.ndarray:
        """Low-level context: remaining subgoal (yaw frame, / scale) and one-hot mode."""
        return np.concatenate(
            [subgoal_context(target, x[:, :3], x[:, 5], self.scale), np.eye(len(MODES))[mode]],
            axis=1,
        )

    def _subgoal(self, x: np.ndarray, raw_g: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Target position (NED, m): :func:`~auvctl.hdao.hierarchy.subgoal_target`."""
        return subgoal_target(x[:, :3], goal, raw_g, self.scale, self.cfg.subgoal_lead)

    # ---------------------------------------------------------------- step
    def env_step(
        self, cores: list[AUVAvoidCore], a: np.ndarray
    ) -> tuple[
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        np.ndarray,
        dict[str, np.ndarray],
        np.ndarray,
    ]:
        """Hold action ``a`` (N, 3) for ``action_repeat`` environment steps on every core.

        Returns the summed reward and reward terms, terminated, truncated, and the state,
        observation and outcome at the step where each slot's episode ended (or the last
        one).  Slots whose episode ended keep being stepped but nothing of theirs counts.
        ``self.fin_change`` receives each slot's summed fin movement |d rudder| + |d stern|
        (rad, applied angles) over the held steps (zeros unless ``lambda_fin_rate`` > 0).
        """
        n = sum(c.n for c in cores)
        r_sum = np.zeros(n)
        fin = np.zeros(n)
        track_fins = self.cfg.lambda_fin_rate > 0.0  # only the penalty needs them
        term = np.zeros(n, bool)
        trunc = np.zeros(n, bool)
        x_after = np.zeros((n, 12))
        obs_after = np.zeros((n, self.obs_dim))
        terms = {k: np.zeros(n) for k in REWARD_TERMS}
        outcome = np.zeros(n, np.int64)
        for _ in range(self.cfg.action_repeat):
            lo = 0
            for core in cores:
                sl = slice(lo, lo + core.n)
                lo += core.n
                live = ~(term[sl] | trunc[sl])
                if not live.any():
                    continue
                fins = core.sim.u[:, 1:3].copy() if track_fins else None
                r, te, tr = core.step(a[sl])
                r_sum[sl] += np.where(live, r, 0.0)
                if fins is not None:
                    moved = np.abs(core.sim.u[:, 1:3] - fins).sum(axis=1)
                    fin[sl] += np.where(live, moved, 0.0)
                for k, val in core.terms.items():
                    terms[k][sl] += np.where(live, val, 0.0)
                term[sl] |= te & live
                trunc[sl] |= tr & live
                x_after[sl][live] = core.sim.x[live]
                obs_after[sl][live] = core.observe()[live]
                outcome[sl][live] = core.outcome[live]
            if (term | trunc).all():
                break
        self.fin_change = fin
        return r_sum, term, trunc, x_after, obs_after, terms, outcome

    # ------------------------------------------------------------ rollout
    def collect(self) -> dict[str, Any]:
        cfg, hier = self.cfg, self.hier
        n, t_len, e = cfg.n_envs, cfg.steps_per_env, cfg.envs_per_scenario
        low_in = self.obs_dim + self.ctx_dim
        obs_buf = np.zeros((t_len, n, low_in), np.float32)
        act_buf = np.zeros((t_len, n, 3), np.float32)
        logp_buf = np.zeros((t_len, n), np.float32)
        rew_buf = np.zeros((t_len, n), np.float64)
        done_buf = np.zeros((t_len, n), np.float64)
        val_buf = np.zeros((t_len, n), np.float64)
        finished: list[tuple[float, int]] = []
        lam = cfg.curiosity
        # hierarchical state: every rollout starts fresh macro steps
        need_h = np.ones(n, bool)
        target = np.zeros((n, 3))
        mode = np.zeros(n, np.int64)
        mac: dict[str, np.ndarray] = {
            "obs": np.zeros((n, self.obs_dim), np.float32),
            "g": np.zeros((n, 3), np.float32),
            "mode": np.zeros(n, np.int64),
            "logp": np.zeros(n),
            "v": np.zeros(n),
            "R": np.zeros(n),
            "disc": np.ones(n),
            "k": np.zeros(n, np.int64),
            "h_mode": np.zeros(n),
        }
        high: list[list[dict[str, Any]]] = [[] for _ in range(n)]

        def close_macro(
            idx: np.ndarray, next_v: np.ndarray, terminal: np.ndarray, chain: np.ndarray
        ) -> None:
            for m, i in enumerate(idx):
                high[i].append(
                    {
                        "obs": mac["obs"][i].copy(),
                        "g": mac["g"][i].copy(),
                        "mode": int(mac["mode"][i]),
                        "logp": float(mac["logp"][i]),
                        "v": float(mac["v"][i]),
                        "R": float(cfg.reward_scale * mac["R"][i]),
                        "disc": float(mac["disc"][i]),
                        "next_v": float(next_v[m]),
                        "terminal": float(terminal[m]),
                        "chain": float(chain[m]),
                    }
                )

        x_all = np.concatenate([c.sim.x for c in self.cores])
        raw = self._raw_obs()
        for t in range(t_len):
            self.rms.update(raw)
            obs = self.rms.normalise(raw).astype(np.float32)
            if hier and need_h.any():
                idx = np.flatnonzero(need_h)
                with torch.no_grad():
                    ot = torch.from_numpy(obs[idx])
                    gm, gls, logits = self.actor_h(ot)
                    g = gm + torch.exp(gls) * torch.randn_like(gm)
                    dist = torch.distributions.Categorical(logits=logits)
                    md = dist.sample()
                    lp = GaussianActor.log_prob(gm, gls, g) + dist.log_prob(md)
                    vh = self.critic_h(ot)
                risk = np.concatenate([c.risk_max for c in self.cores])[idx]
                goals = np.concatenate([c.goal for c in self.cores])
                right = right_mode(risk, *cfg.mode_risk)
                md_np = md.numpy()
                target[idx] = self._subgoal(x_all[idx], g.numpy().astype(np.float64), goals[idx])
                mode[idx] = md_np
                mac["obs"][idx], mac["g"][idx], mac["mode"][idx] = obs[idx], g.numpy(), md_np
                mac["logp"][idx], mac["v"][idx] = lp.numpy(), vh.numpy()
                mac["R"][idx] = np.where(md_np == right, cfg.r_root, -cfg.r_root)
                mac["disc"][idx], mac["k"][idx] = 1.0, 0
                mac["h_mode"][idx] = dist.entropy().numpy()
                need_h[idx] = False
            x_in = np.concatenate([obs, self._context(target, x_all, mode)], 1) if hier else obs
            x_in = x_in.astype(np.float32)
            with torch.no_grad():
                ot = torch.from_numpy(x_in)
                mean, log_std = self.actor(ot)
                a = mean + torch.exp(log_std) * torch.randn_like(mean)
                logp = GaussianActor.log_prob(mean, log_std, a)
                v = self.critic(ot)
                h_low = GaussianActor.entropy(log_std).numpy()
            a_np = a.numpy().astype(np.float64)
            r_env, term, trunc, x_after, obs_after, terms, outcome = self.env_step(self.cores, a_np)
            done = term | trunc
            # --- rewards of both levels
            if hier:
                d_sub = np.linalg.norm(target - x_after[:, :3], axis=1)
                bearing = np.arctan2(target[:, 1] - x_after[:, 1], target[:, 0] - x_after[:, 0])
                herr = (bearing - x_after[:, 5] + np.pi) % (2 * np.pi) - np.pi
                r_low = low_level_reward(
                    terms, mode, d_sub, herr, cfg.lambda_subgoal, cfg.lambda_subgoal_heading
                )
                bonus = h_low + mac["h_mode"]
            else:
                r_low = r_env
                bonus = h_low
            if cfg.lambda_fin_rate > 0.0:  # smooth fins: - lambda |d rudder| + |d stern|
                r_low = r_low - cfg.lambda_fin_rate * self.fin_change
            if lam > 0.0:  # curiosity: R_aug = (1 - lambda) R + lambda R_bonus
                r_low = (1.0 - lam) * r_low + lam * bonus
            macro_end = np.zeros(n, bool)
            if hier:
                r_h = (1.0 - lam) * r_env + lam * bonus if lam > 0.0 else r_env
                mac["R"] += mac["disc"] * r_h
                mac["disc"] *= cfg.gamma
                mac["k"] += 1
                macro_end = (mac["k"] >= cfg.macro_steps) | (d_sub < cfg.subgoal_reached) | done
            # --- bootstraps: time limits (both levels) and subgoal switches (low level)
            boot = np.zeros(n)
            cut = (trunc & ~term) | (macro_end & ~done)
            if cut.any() or macro_end.any():
                obs_n = self.rms.normalise(obs_after).astype(np.float32)
                xb = obs_n
                if hier:
                    xb = np.concatenate([obs_n, self._context(target, x_after, mode)], 1)
                with torch.no_grad():
                    vb = self.critic(torch.from_numpy(xb.astype(np.float32))).numpy()
                    vh_next = self.critic_h(torch.from_numpy(obs_n)).numpy() if hier else None
                boot[cut] = vb[cut]
                if hier and macro_end.any():
                    idx = np.flatnonzero(macro_end)
                    close_macro(idx, vh_next[idx], term[idx], ~done[idx])
                    need_h[idx] = True
            obs_buf[t], act_buf[t], logp_buf[t], val_buf[t] = x_in, a.numpy(), logp.numpy(), v
            rew_buf[t] = cfg.reward_scale * r_low + cfg.gamma * boot
            done_buf[t] = done | macro_end
            # --- episode ends: log and reset
            self.ep_return += r_env
            for g in np.flatnonzero(done):
                finished.append((float(self.ep_return[g]), int(outcome[g] == SUCCESS)))
                j, i = divmod(int(g), e)
                self._reset_slot(j, i)
            if done.any():
                for j, core in enumerate(self.cores):
                    if done[j * e : (j + 1) * e].any():
                        core.refresh()
            if hier:  # vehicle states for the subgoal bookkeeping
                x_all = np.concatenate([c.sim.x for c in self.cores])
            raw = self._raw_obs()
            self.step += n * cfg.action_repeat
        self.rms.update(raw)
        obs = self.rms.normalise(raw).astype(np.float32)
        x_in = np.concatenate([obs, self._context(target, x_all, mode)], 1) if hier else obs
        with torch.no_grad():
            last_v = self.critic(torch.from_numpy(x_in.astype(np.float32))).numpy()
        next_v = np.concatenate([val_buf[1:], last_v[None].astype(np.float64)])
        adv, ret = smdp_gae(
            rew_buf,
            val_buf,
            next_v,
            np.full_like(rew_buf, cfg.gamma),
            done_buf,
            1.0 - done_buf,
            cfg.gae_lambda,
        )
        batch: dict[str, Any] = {
            "obs": obs_buf.reshape(-1, low_in),
            "act": act_buf.reshape(-1, 3),
            "logp": logp_buf.ravel(),
            "adv": adv.astype(np.float32).ravel(),
            "ret": ret.astype(np.float32).ravel(),
            "finished": finished,
        }
        if hier:
            # the macro steps still open are closed as truncated (bootstrapped)
            idx = np.flatnonzero(~need_h)
            if len(idx):
                with torch.no_grad():
                    vh_last = self.critic_h(torch.from_numpy(obs[idx])).numpy()
                close_macro(idx, vh_last, np.zeros(len(idx)), np.zeros(len(idx)))
            batch["high"] = self._high_batch(high)
        return batch

    def _high_batch(self, high: list[list[dict[str, Any]]]) -> dict[str, np.ndarray]:
        """SMDP advantages per environment, then one flat batch of macro transitions."""
        cols: dict[str, list[Any]] = {k: [] for k in ("obs", "g", "mode", "logp", "adv", "ret")}
        for seq in high:
            if not seq:
                continue
            adv, ret = smdp_gae(
                np.array([h["R"] for h in seq]),
                np.array([h["v"] for h in seq]),
                np.array([h["next_v"] for h in seq]),
                np.array([h["disc"] for h in seq]),
                np.array([h["terminal"] for h in seq]),
                np.array([h["chain"] for h in seq]),
                self.cfg.gae_lambda,
            )
            for h, a_k, r_k in zip(seq, adv, ret, strict=True):
                for k in ("obs", "g", "mode", "logp"):
                    cols[k].append(h[k])
                cols["adv"].append(a_k)
                cols["ret"].append(r_k)
        return {
            "obs": np.asarray(cols["obs"], np.float32),
            "g": np.asarray(cols["g"], np.float32),
            "mode": np.asarray(cols["mode"], np.int64),
            "logp": np.asarray(cols["logp"], np.float32),
            "adv": np.asarray(cols["adv"], np.float32),
            "ret": np.asarray(cols["ret"], np.float32),
        }

    # ------------------------------------------------------------- update
    def _ppo_epochs(
        self,
        size: int,
        policy_loss: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor]],
        value_loss: Callable[[torch.Tensor], torch.Tensor],
        actor: torch.nn.Module,
        critic: torch.nn.Module,
        opt_a: torch.optim.Optimizer,
        opt_c: torch.optim.Optimizer,
    ) -> dict[str, float]:
        """Clipped-surrogate epochs over minibatches; ``policy_loss(mb)`` returns
        (surrogate loss, entropy, approximate KL) and ``value_loss(mb)`` the critic's."""
        cfg = self.cfg
        stats = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "approx_kl": 0.0}
        n_mb = 0
        for _ in range(cfg.epochs):
            order = self.rng.permutation(size)
            for start in range(0, size, cfg.batch_size):
                mb = torch.from_numpy(order[start : start + cfg.batch_size])
                pg, ent, kl = policy_loss(mb)
                loss_a = pg - cfg.ent_coef * ent
                opt_a.zero_grad()
                loss_a.backward()
                torch.nn.utils.clip_grad_norm_(actor.parameters(), cfg.max_grad_norm)
                opt_a.step()
                loss_v = value_loss(mb)
                opt_c.zero_grad()
                loss_v.backward()
                torch.nn.utils.clip_grad_norm_(critic.parameters(), cfg.max_grad_norm)
                opt_c.step()
                stats["policy_loss"] += pg.item()
                stats["value_loss"] += loss_v.item()
                stats["entropy"] += ent.item()
                stats["approx_kl"] += kl.item()
                n_mb += 1
        return {k: v / max(n_mb, 1) for k, v in stats.items()}

    @staticmethod
    def _surrogate(
        logp: torch.Tensor, old_logp: torch.Tensor, adv: torch.Tensor, clip: float
    ) -> tuple[torch.Tensor, torch.Tensor]:
        ratio = torch.exp(logp - old_logp)
        adv = (adv - adv.mean()) / (adv.std() + 1e-8) if adv.numel() > 1 else adv
        pg = -torch.min(ratio * adv, torch.clamp(ratio, 1 - clip, 1 + clip) * adv).mean()
        with torch.no_grad():
            kl = ((ratio - 1) - torch.log(ratio)).mean()
        return pg, kl

    def learn(self, batch: dict[str, Any]) -> dict[str, float]:
        cfg = self.cfg
        obs = torch.from_numpy(batch["obs"])
        act = torch.from_numpy(batch["act"])
        old_logp = torch.from_numpy(batch["logp"])
        adv_all = torch.from_numpy(batch["adv"])
        ret = torch.from_numpy(batch["ret"])

        def low_policy(mb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            mean, log_std = self.actor(obs[mb])
            logp = GaussianActor.log_prob(mean, log_std, act[mb])
            pg, kl = self._surrogate(logp, old_logp[mb], adv_all[mb], cfg.clip)
            return pg, GaussianActor.entropy(log_std).mean(), kl

        def low_value(mb: torch.Tensor) -> torch.Tensor:
            return 0.5 * ((self.critic(obs[mb]) - ret[mb]) ** 2).mean()

        stats = self._ppo_epochs(
            obs.shape[0], low_policy, low_value, self.actor, self.critic, self.opt_a, self.opt_c
        )
        if self.hier and len(batch["high"]["obs"]):
            hb = {k: torch.from_numpy(v) for k, v in batch["high"].items()}

            def high_policy(mb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
                gm, gls, logits = self.actor_h(hb["obs"][mb])
                logp = GaussianActor.log_prob(gm, gls, hb["g"][mb])
                logp = logp + HighLevelActor.mode_log_prob(logits, hb["mode"][mb])
                pg, kl = self._surrogate(logp, hb["logp"][mb], hb["adv"][mb], cfg.clip)
                ent = GaussianActor.entropy(gls) + HighLevelActor.mode_entropy(logits)
                return pg, ent.mean(), kl

            def high_value(mb: torch.Tensor) -> torch.Tensor:
                return 0.5 * ((self.critic_h(hb["obs"][mb]) - hb["ret"][mb]) ** 2).mean()

            hs = self._ppo_epochs(
                len(batch["high"]["obs"]),
                high_policy,
                high_value,
                self.actor_h,
                self.critic_h,
                self.opt_ah,
                self.opt_ch,
            )
            stats.update({f"high_{k}": v for k, v in hs.items()})
        return stats

    # --------------------------------------------------------- evaluation
    def act_deterministic(self, core: AUVAvoidCore, state: dict[str, np.ndarray]) -> np.ndarray:
        """Deterministic actions for every slot of ``core`` (mean subgoal, most likely
        mode, mean action); ``state`` holds the hierarchical bookkeeping between calls."""
        raw = core.observe().astype(np.float64)
        obs = self.rms.normalise(raw).astype(np.float32)
        x = core.sim.x
        if not self.hier:
            with torch.no_grad():
                return self.actor(torch.from_numpy(obs))[0].numpy().astype(np.float64)
        need = state["need"]
        if need.any():
            idx = np.flatnonzero(need)
            with torch.no_grad():
                gm, _, logits = self.actor_h(torch.from_numpy(obs[idx]))
            state["target"][idx] = self._subgoal(
                x[idx], gm.numpy().astype(np.float64), core.goal[idx]
            )
            state["mode"][idx] = logits.argmax(-1).numpy()
            state["k"][idx] = 0
            need[idx] = False
        x_in = np.concatenate([obs, self._context(state["target"], x, state["mode"])], 1)
        with torch.no_grad():
            a = self.actor(torch.from_numpy(x_in.astype(np.float32)))[0].numpy()
        return a.astype(np.float64)

    def after_step(self, core: AUVAvoidCore, state: dict[str, np.ndarray]) -> None:
        """Advance the hierarchical bookkeeping of :meth:`act_deterministic`."""
        if not self.hier:
            return
        state["k"] += 1
        d = np.linalg.norm(state["target"] - core.sim.x[:, :3], axis=1)
        state["need"] |= (state["k"] >= self.cfg.macro_steps) | (d < self.cfg.subgoal_reached)

    def new_policy_state(self, n: int) -> dict[str, np.ndarray]:
        return {
            "need": np.ones(n, bool),
            "target": np.zeros((n, 3)),
            "mode": np.zeros(n, np.int64),
            "k": np.zeros(n, np.int64),
        }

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
            state = self.new_policy_state(core.n)
            while not done.all():
                a = self.act_deterministic(core, state)
                r, term, trunc, _, _, _, out = self.env_step([core], a)
                self.after_step(core, state)
                ret += np.where(done, 0.0, r)
                newly = (term | trunc) & ~done
                outcome[newly] = out[newly]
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
    def _modules(self) -> dict[str, torch.nn.Module]:
        mods: dict[str, torch.nn.Module] = {"actor": self.actor, "critic": self.critic}
        if self.hier:
            mods.update({"actor_h": self.actor_h, "critic_h": self.critic_h})
        return mods

    def _optimisers(self) -> dict[str, torch.optim.Optimizer]:
        opts = {"opt_actor": self.opt_a, "opt_critic": self.opt_c}
        if self.hier:
            opts.update({"opt_actor_h": self.opt_ah, "opt_critic_h": self.opt_ch})
        return opts

    def state(self) -> tuple[dict[str, Any], dict[str, Any]]:
        tensors: dict[str, Any] = {}
        for name, mod in self._modules().items():
            for k, v in mod.state_dict().items():
                tensors[f"{name}.{k}"] = v
        meta: dict[str, Any] = {
            "config": self.cfg.as_dict(),
            "obs_dim": self.obs_dim,
            "observation_space": {"low": -10.0, "high": 10.0, "shape": [self.obs_dim]},
            "action_space": {"low": -1.0, "high": 1.0, "shape": [3]},
            "step": self.step,
            "update": self.update,
            "wall_s": self.wall,
            "episode_counter": self.episode_counter,
            "best_success": self.best_success,
            "rng": self.rng.bit_generator.state,
            "rms_count": self.rms.count,
        }
        for name, opt in self._optimisers().items():
            meta[name] = flatten_state(opt.state_dict(), name, tensors)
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
        # settings added since the checkpoint was written take their defaults
        saved = TrainConfig.from_dict(meta["config"]).as_dict()
        if resume_identity(saved) != resume_identity(self.cfg.as_dict()):
            raise ValueError(
                f"{self.out} was trained with another configuration; use another --out"
            )
        torch_t = {k: torch.from_numpy(np.array(v)) for k, v in tensors.items()}
        for name, mod in self._modules().items():
            pre = name + "."
            mod.load_state_dict({k[len(pre) :]: v for k, v in torch_t.items() if k.startswith(pre)})
        for name, opt in self._optimisers().items():
            opt.load_state_dict(unflatten_state(meta[name], tensors, as_torch=True))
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
        if self.hier:
            tensors.update({f"actor_h.{k}": v for k, v in self.actor_h.state_dict().items()})
        tensors["rms.mean"], tensors["rms.var"] = self.rms.mean, self.rms.var
        meta = {
            "config": self.cfg.as_dict(),
            "obs_dim": self.obs_dim,
            "step": self.step,
            "update": self.update,
            "kind": "policy",
            "selection": "best mean success on the train-eval seeds"
            if name == "best_policy"
            else "final",
        }
        return save_checkpoint(self.out / name, tensors, meta)

    # ----------------------------------------------------------------- run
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
            append_row(
                self.out / "train.csv",
                TRAIN_COLUMNS,
                {
                    "update": self.update,
                    "step": self.step,
                    "wall_s": round(self.wall, 3),
                    "episodes": len(fin),
                    "mean_return": float(np.mean([f[0] for f in fin])) if fin else float("nan"),
                    "success_rate": float(np.mean([f[1] for f in fin])) if fin else float("nan"),
                    **stats,
                    "steps_per_s": self.cfg.steps_per_env
                    * self.cfg.n_envs
                    * self.cfg.action_repeat
                    / dt,
                },
            )
            if self.update % self.cfg.eval_every == 0 or self.step >= total:
                rows = self.evaluate()
                for r in rows:
                    append_row(
                        self.out / "eval.csv",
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
