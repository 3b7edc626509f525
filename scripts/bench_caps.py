"""CAPS cost, measured side by side in one process (docs/research-log.md, 2026-12-21).

Three variants, alternating, one thread: the whole-minibatch CAPS in three actor passes
that trained the weights in models/ ("before", reproduced here), the current one-pass CAPS
on 256 rows of each minibatch ("after"), and no CAPS. Environment steps per second with
updates (collection and learning), as ``auvctl bench train`` counts them.

    python scripts/bench_caps.py [UPDATES]
"""

from __future__ import annotations

import sys

import torch

from auvctl.hdao.bench import _bench_ppo_family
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
    """(env-steps/s with updates, s per update), measured as ``auvctl bench train`` does."""
    Trainer._low_forward = forward
    off = None if caps else {"caps_temporal": 0.0, "caps_spatial": 0.0}
    r = _bench_ppo_family(method, updates, off)
    return r["env_steps_per_s"], r["update_s"]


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
