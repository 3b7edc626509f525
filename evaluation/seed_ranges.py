"""The documented episode seed ranges, and who may draw from which.

An episode seed is ``auvctl.seeds.episode_seed(purpose, base_seed, scenario, i)``: a range
is a purpose and a base seed, and distinct ranges are independent streams (two share a
63-bit seed with probability about 2^-63 per pair; ``tests/test_seeds.py`` checks the
ranges below pairwise on their first episodes).

| range | purpose, base | who draws from it |
|---|---|---|
| training | ``train``, the training seed | the trainers (shipped seeds 0-4, tuning 10-99) |
| train-eval | ``train-eval``, 0 | periodic evaluation and ``auvctl ship`` |
| tune-eval | ``train-eval``, :data:`TUNE_EVAL_BASE` | ``auvctl tune``'s objective |
| paper protocol | ``compare``, 2026 | ``auvctl compare``, ``make results`` (exploratory) |
| development | ``compare``, 777 and 778 | prototyping, the power analysis' pilot |
| held-out | ``compare``, 9001 | ``make heldout`` (exploratory) |
| robustness | ``compare``, 4242 | ``make robustness`` (exploratory) |
| confirmatory | ``compare``, a sealed base >= 2^59 | ``auvctl confirm`` only |

The confirmatory base seeds are derived from the frozen code, weights and protocol
(:mod:`auvctl.evaluation.protocol`) and always have bit 59 set; the command lines of
``compare`` and ``robustness`` take base seeds below :data:`MAX_CLI_SEED` only, and
nothing else draws ``compare`` seeds, so no command but ``auvctl confirm`` reaches them.
"""

from __future__ import annotations

PAPER_SEED = 2026
DEV_SEEDS = (777, 778)
HELDOUT_SEED = 9001
ROBUSTNESS_SEED = 4242
SHIP_EVAL_BASE = 0
TUNE_EVAL_BASE = 1
#: base seeds a command line accepts are below this; sealed ones are at least SEALED_MIN
MAX_CLI_SEED = 2**32
SEALED_MIN = 2**59

#: ``compare`` base seeds that committed tables use: development scripts refuse them
TABLE_SEEDS = frozenset({PAPER_SEED, HELDOUT_SEED, ROBUSTNESS_SEED})

#: (purpose, base seed, what draws from it); training seeds are ``("train", s)``
RANGES: tuple[tuple[str, int, str], ...] = (
    ("compare", PAPER_SEED, "paper protocol (auvctl compare, make results)"),
    *(("compare", s, "development") for s in DEV_SEEDS),
    ("compare", HELDOUT_SEED, "held-out conditions (make heldout)"),
    ("compare", ROBUSTNESS_SEED, "robustness tier (make robustness)"),
    ("train-eval", SHIP_EVAL_BASE, "periodic evaluation and ship"),
    ("train-eval", TUNE_EVAL_BASE, "auvctl tune's objective (tune-eval)"),
)
