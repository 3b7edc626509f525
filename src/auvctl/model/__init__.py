"""The shared REMUS 100 model: parameters and CasADi symbolic dynamics."""

from auvctl.model.parameters import (
    REMUS100,
    Param,
    Parameters,
    UnknownParameterError,
    parse_overrides,
    remus100_parameters,
)
from auvctl.model.remus100 import (
    INPUT_NAMES,
    NU,
    NX,
    STATE_NAMES,
    AUVModel,
    initial_state,
)

__all__ = [
    "INPUT_NAMES",
    "NU",
    "NX",
    "REMUS100",
    "STATE_NAMES",
    "AUVModel",
    "Param",
    "Parameters",
    "UnknownParameterError",
    "initial_state",
    "parse_overrides",
    "remus100_parameters",
]
