"""Episode seeds, kept apart by purpose.

``compare`` evaluates on seeds derived from its base seed; training evaluates its
checkpoints on seeds of a different purpose, so no tuning ever sees compare's episodes:

    episode_seed(purpose, base_seed, scenario, i) =
        SeedSequence(entropy=base_seed, spawn_key=(PURPOSES[purpose], crc32(scenario), i))

Distinct spawn keys give independent streams; two purposes share a 63-bit seed with
probability about 2^-63 per pair.
"""

from __future__ import annotations

import zlib

import numpy as np

PURPOSES = {"compare": 0, "train": 1, "train-eval": 2}


def episode_seed(purpose: str, base_seed: int, scenario: str, index: int) -> int:
    """The episode seed (0 <= seed < 2**63) of run ``index`` of ``scenario``."""
    if purpose not in PURPOSES:
        raise ValueError(f"unknown seed purpose {purpose!r}; use {', '.join(PURPOSES)}")
    if base_seed < 0 or index < 0:
        raise ValueError("seeds and indices must be non-negative")
    ss = np.random.SeedSequence(
        entropy=int(base_seed),
        spawn_key=(PURPOSES[purpose], zlib.crc32(scenario.encode()), int(index)),
    )
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
