"""Training machinery shared by the learned methods: safe checkpoints and numpy inference
(the trainers follow in the training issue)."""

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
