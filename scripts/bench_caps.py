"""CAPS cost, measured side by side in one process (docs/research-log.md, 2026-12-21).

Three variants, alternating, one thread: the whole-minibatch CAPS in three actor passes
that trained the weights in models/ ("before", reproduced here), the current one-pass CAPS
on 256 rows of each minibatch ("after"), and no CAPS. Environment steps per second with
updates (collection and learning), as ``auvctl bench train`` counts them.

    python scripts/bench_caps.py [UPDATES]
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import torch

from auvctl.hdao.config import METHOD_CONFIGS
from auvctl.hdao.trainer import Trainer

AFTER = Trainer._low_forward


def before(self, obs, nxt, mb):
    """The policy's pass, then one pass per CAPS term over the whole minibatch."""
    cfg = self.cfg
    mean, log_std = self.agent.actor(obs[mb])
    loss = torch.zeros(())
    if cfg.caps_temporal > 0.0:
        nx = nxt[mb]
        ok = nx >= 0
        if ok.any():
            mean_next = self.agent.actor(obs[nx[ok]])[0]
            loss = loss + cfg.caps_temporal * (mean[ok] - mean_next).norm(dim=-1).mean()
    if cfg.caps_spatial > 0.0:
        x = obs[mb]
        near = self.agent.actor(x + cfg.caps_sigma * torch.randn_like(x))[0]
        loss = loss + cfg.caps_spatial * (mean - near).norm(dim=-1).mean()
    return mean, log_std, loss


def rate(method: str, forward, updates: int, caps: bool) -> tuple[float, float]:
    """(env-steps/s with updates, s per update) of ``updates`` rollouts and updates."""
    Trainer._low_forward = forward
    cfg = dataclasses.replace(METHOD_CONFIGS[method], eval_every=10**9, checkpoint_every=10**9)
    if not caps:
        cfg = dataclasses.replace(cfg, caps_temporal=0.0, caps_spatial=0.0)
    with tempfile.TemporaryDirectory() as tmp:
        tr = Trainer(cfg, Path(tmp), log=lambda m: None)
        tr.collect()  # warm-up
        collect = learn = 0.0
        steps = 0
        for _ in range(updates):
            t0, s0 = time.perf_counter(), tr.step
            batch = tr.collect()
            t1 = time.perf_counter()
            tr.learn(batch)
            collect, learn = collect + t1 - t0, learn + time.perf_counter() - t1
            steps += tr.step - s0
        tr.close()
    return steps / (collect + learn), learn / updates


def main() -> None:
    torch.set_num_threads(1)
    updates = int(sys.argv[1]) if len(sys.argv) > 1 else 4
    variants = (("before", before, True), ("after", AFTER, True), ("no CAPS", AFTER, False))
    for method in ("ppo", "hdao"):
        res: dict[str, list[tuple[float, float]]] = {name: [] for name, _, _ in variants}
        for _ in range(2):
            for name, forward, caps in variants:
                res[name].append(rate(method, forward, updates, caps))
        for name, got in res.items():
            sps = [r[0] for r in got]
            upd = sum(r[1] for r in got) / len(got)
            rounds = ", ".join(f"{x:,.0f}" for x in sps)
            print(f"{method} {name}: {sum(sps) / len(sps):,.0f} env-steps/s with updates "
                  f"(rounds {rounds}); {upd:.2f} s per update", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
