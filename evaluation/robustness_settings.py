"""The robustness tier's defaults, in a module that imports nothing (``auvctl robustness
--help`` reads them without loading the environment; :mod:`.robustness` checks that the
sweep names are its own)."""

#: base seed of the robustness runs (a documented range: auvctl.evaluation.seed_ranges)
ROBUSTNESS_SEED = 4242
ROBUSTNESS_RUNS = 50
#: the built-in sweeps, in :data:`auvctl.evaluation.robustness.SWEEPS`'s order
SWEEP_NAMES: tuple[str, ...] = (
    "mismatch",
    "actuator-delay",
    "fin-rate",
    "thrust",
    "stuck-fin",
    "density",
    "pursuers",
    "gate",
    "sensing",
    "current-knowledge",
)
