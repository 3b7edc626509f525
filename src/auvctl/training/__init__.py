"""Training machinery shared by the learned methods (checkpoints; trainers follow)."""

from auvctl.training.checkpoint import (
    CheckpointError,
    flatten_state,
    load_checkpoint,
    save_checkpoint,
    unflatten_state,
)

__all__ = [
    "CheckpointError",
    "flatten_state",
    "load_checkpoint",
    "save_checkpoint",
    "unflatten_state",
]
