"""Episode seeds, kept apart by purpose.

Every episode seed is drawn from a *range*: a purpose and a base seed.

    episode_seed(purpose, base_seed, scenario, i) =
        SeedSequence(entropy=base_seed, spawn_key=(PURPOSES[purpose], crc32(scenario), i))

Distinct spawn keys give independent streams; two ranges share a 63-bit seed with
probability about 2^-63 per pair, and ``tests/test_seeds.py`` checks the documented ranges
(:data:`RANGES`) pairwise on their first episodes.  Who may draw from which purpose:

* ``train``       training episodes (base seed = the training seed);
* ``train-eval``  the trainers' periodic evaluation and ``auvctl ship``'s choice (base 0);
* ``tune-eval``   ``auvctl tune``'s objective (base 0): never ship's, never compare's;
* ``compare``     ``auvctl compare`` (the paper protocol's base 2026, the development
  seeds, the held-out conditions' bases, the robustness tier's);
* ``confirm``     the sealed confirmatory episodes: only ``auvctl confirm`` (``make
  confirm``) draws them, from a base seed derived from the frozen code, weights and
  protocol (:mod:`auvctl.evaluation.protocol`); no command line option reaches them.
"""

from __future__ import annotations

import zlib

import numpy as np

PURPOSES = {"compare": 0, "train": 1, "train-eval": 2, "tune-eval": 3, "confirm": 4}

#: base seed of the paper protocol's ``compare`` (exploratory: looked at many times)
PAPER_SEED = 2026
#: development seeds of ``compare`` (prototyping, pilots for the power analysis)
DEV_SEEDS = (777, 778)
#: base seeds of ``make heldout``'s ``compare`` runs, one per condition, so that the four
#: conditions are four replications, not one set of episodes (exploratory; the confirmatory
#: protocol derives its own sealed seed per condition)
HELDOUT_SEEDS = {"nominal": 9001, "strong-current": 9002, "more-obstacles": 9003,
                 "cmems-scs": 9004}  # fmt: skip
HELDOUT_SEED = HELDOUT_SEEDS["nominal"]
#: base seed of the robustness tier's ``compare`` runs (exploratory)
ROBUSTNESS_SEED = 4242
#: base seed of the ``train-eval`` and ``tune-eval`` ranges
EVAL_BASE = 0

#: ``compare`` base seeds that committed tables use: development scripts refuse them
TABLE_SEEDS = frozenset({PAPER_SEED, ROBUSTNESS_SEED, *HELDOUT_SEEDS.values()})

#: the documented ranges (purpose, base seed, what draws from it); training seeds
#: 0-99 are ``("train", s)``; the confirmatory base is derived, so it is not listed
RANGES: tuple[tuple[str, int, str], ...] = (
    ("compare", PAPER_SEED, "paper protocol (auvctl compare, make results)"),
    *(("compare", s, "development") for s in DEV_SEEDS),
    *(("compare", s, f"held-out condition {c} (make heldout)") for c, s in HELDOUT_SEEDS.items()),
    ("compare", ROBUSTNESS_SEED, "robustness tier"),
    ("train-eval", EVAL_BASE, "periodic evaluation and ship"),
    ("tune-eval", EVAL_BASE, "auvctl tune's objective"),
)


def episode_seed(purpose: str, base_seed: int, scenario: str, index: int) -> int:
    """The episode seed (0 <= seed < 2**63) of run ``index`` of ``scenario``."""
    if purpose not in PURPOSES:
        raise ValueError(f"unknown seed purpose {purpose!r}; use {', '.join(PURPOSES)}")
    if isinstance(base_seed, bool) or isinstance(index, bool):
        raise ValueError("seeds and indices are integers, not booleans")
    if base_seed < 0 or index < 0:
        raise ValueError("seeds and indices must be non-negative")
    ss = np.random.SeedSequence(
        entropy=int(base_seed),
        spawn_key=(PURPOSES[purpose], zlib.crc32(scenario.encode()), int(index)),
    )
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
