"""What every trainer shares (stable-baselines3's ``BaseAlgorithm`` in small): the run
folder, the curves (train.csv, eval.csv), periodic evaluation on the "train-eval" seeds,
the best-policy export, and safe checkpoints with the configuration check on resume.

A subclass says what it trains and how: ``train()`` (its loop), ``evaluate()``,
``training_state()`` / ``restore_training_state()`` (exactly what a resume needs, listed
by name) and ``policy_tensors()`` (what a controller loads).  Files in ``out``:

* ``config.json`` - the configuration; ``train.csv`` / ``eval.csv`` - the curves;
* ``checkpoint.{json,safetensors}`` - everything to resume;
* ``best_policy.*`` (best mean success on the train-eval seeds so far) and ``policy.*``
  (the final one).
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from auvctl.errors import UserError
from auvctl.training.checkpoint import load_checkpoint, save_checkpoint
from auvctl.training.runlog import EVAL_COLUMNS, append_row, resume_identity

#: the saved counters every trainer has (beside its own ``training_state``)
BASE_STATE = ("wall_s", "best_success")


class StopTraining(Exception):
    """Raised by an evaluation callback to end training early (e.g. a tuning trial's CPU
    budget is spent); the caller exports what it needs (:meth:`TrainerBase.export_policy`)."""


class TrainerBase(ABC):
    """A resumable trainer writing into ``out``; ``cfg`` is a frozen configuration dataclass
    with ``as_dict``/``from_dict``, ``seed``, ``total_steps`` and ``torch_threads``."""

    #: the configuration class (to read a checkpoint's configuration with today's defaults)
    config_cls: ClassVar[Any]
    #: train.csv's columns
    train_columns: ClassVar[tuple[str, ...]]

    def __init__(self, cfg: Any, out: Path, log: Callable[[str], None] = print) -> None:
        self.cfg, self.out, self.log = cfg, Path(out), log
        torch.set_num_threads(cfg.torch_threads)
        self.wall = 0.0  # s of training (evaluations excluded where the trainer can)
        self.best_success = -1.0  # mean train-eval success of best_policy
        self.tensorboard: Any = None  # a SummaryWriter once enable_tensorboard is called
        #: called as ``f(evaluation_index, env_steps, mean_success)`` after every periodic
        #: evaluation; may raise :class:`StopTraining` (or a tuner's prune signal)
        self.evaluation_callbacks: list[Callable[[int, int, float], None]] = []
        self.evaluations = 0  # periodic evaluations in this process

    def enable_tensorboard(self, logdir: Path) -> None:
        """Also log the curves to TensorBoard in ``logdir`` (needs the ``tensorboard``
        extra); the CSV files stay the record."""
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            raise UserError(
                "--tensorboard needs TensorBoard: pip install 'auvctl[tensorboard]'"
            ) from None
        self.tensorboard = SummaryWriter(str(logdir))

    # ----------------------------------------------------------- subclass
    @property
    @abstractmethod
    def env_steps(self) -> int:
        """Environment (0.1 s) steps so far, over all environments."""

    @property
    @abstractmethod
    def obs_dim(self) -> int:
        """Size of the environment's observation."""

    @abstractmethod
    def train(self, total_steps: int | None = None) -> None:
        """Train until ``total_steps`` environment steps (default: the configuration's)."""

    @abstractmethod
    def evaluate(self) -> list[dict[str, Any]]:
        """Deterministic policy on the "train-eval" seeds: one row per scenario with the
        :data:`~auvctl.training.runlog.EVAL_COLUMNS` from ``scenario`` on."""

    @abstractmethod
    def training_state(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """(tensors, JSON-able metadata): all a resume needs beyond :data:`BASE_STATE`."""

    @abstractmethod
    def restore_training_state(self, tensors: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        """The inverse of :meth:`training_state`."""

    @abstractmethod
    def policy_tensors(self) -> dict[str, Any]:
        """What the method's controller loads (actor weights, observation statistics)."""

    def policy_meta(self) -> dict[str, Any]:
        """Extra sidecar entries of an exported policy."""
        return {}

    # --------------------------------------------------------- shared work
    def close(self) -> None:
        """Flush and close what the run holds open (TensorBoard)."""
        if self.tensorboard is not None:
            self.tensorboard.close()
            self.tensorboard = None

    def begin(self, total: int) -> None:
        """Create the run folder and write ``config.json``."""
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "config.json").write_text(json.dumps(self.cfg.as_dict(), indent=1) + "\n")

    def record_training(self, row: dict[str, Any]) -> None:
        """One train.csv row (:attr:`train_columns`), and TensorBoard scalars if enabled."""
        append_row(self.out / "train.csv", self.train_columns, row)
        if self.tensorboard is not None:
            for k in self.train_columns:
                if k not in ("update", "step") and isinstance(row[k], int | float):
                    self.tensorboard.add_scalar(f"train/{k}", row[k], self.env_steps)

    def periodic_evaluation(self, update: int) -> float:
        """Evaluate, write eval.csv, log one line, export ``best_policy`` if it is the best
        so far (chosen on train-eval seeds only).  Returns the mean success."""
        rows = self.evaluate()
        for r in rows:
            append_row(
                self.out / "eval.csv",
                EVAL_COLUMNS,
                {"update": update, "step": self.env_steps, "wall_s": round(self.wall, 3), **r},
            )
        mean_success = float(np.mean([r["success_rate"] for r in rows]))
        if self.tensorboard is not None:
            for r in rows:
                for k in ("success_rate", "collision_rate", "mean_return"):
                    self.tensorboard.add_scalar(f"eval/{r['scenario']}/{k}", r[k], self.env_steps)
            self.tensorboard.add_scalar("eval/mean_success", mean_success, self.env_steps)
            self.tensorboard.flush()
        self.log(
            f"update {update}, step {self.env_steps}: eval success "
            + ", ".join(f"{r['scenario']} {100 * r['success_rate']:.0f} %" for r in rows)
        )
        if mean_success > self.best_success:
            self.best_success = mean_success
            self.export_policy("best_policy")
        self.evaluations += 1
        for callback in self.evaluation_callbacks:
            callback(self.evaluations, self.env_steps, mean_success)
        return mean_success

    def save(self, name: str = "checkpoint") -> Path:
        """Write the checkpoint ``out/name.{json,safetensors}``."""
        tensors, meta = self.training_state()
        meta = {"config": self.cfg.as_dict(), "obs_dim": self.obs_dim, **meta}
        meta.update(dict(zip(BASE_STATE, (self.wall, self.best_success), strict=True)))
        return save_checkpoint(self.out / name, tensors, meta)

    def load(self, name: str = "checkpoint") -> None:
        """Resume from ``out/name``; refused (ValueError) for another configuration."""
        tensors, side = load_checkpoint(self.out / name)
        meta = side["meta"]
        # settings added since the checkpoint was written take their defaults
        saved = self.config_cls.from_dict(meta["config"]).as_dict()
        if resume_identity(saved) != resume_identity(self.cfg.as_dict()):
            raise ValueError(
                f"{self.out} was trained with another configuration; use another --out"
            )
        self.restore_training_state(tensors, meta)
        self.wall = float(meta[BASE_STATE[0]])
        self.best_success = float(meta[BASE_STATE[1]])
        self._trim_curves()

    def _trim_curves(self) -> None:
        """Drop curve rows written after the checkpoint (a run stopped between checkpoints
        repeats them on resume; the curves must not hold them twice)."""
        for name in ("train.csv", "eval.csv"):
            path = self.out / name
            if not path.exists():
                continue
            lines = path.read_text().splitlines(keepends=True)
            if not lines:
                continue
            col = lines[0].rstrip("\n").split(",").index("step")
            keep = [ln for ln in lines[1:] if int(ln.split(",")[col]) <= self.env_steps]
            if len(keep) < len(lines) - 1:
                path.write_text(lines[0] + "".join(keep))

    def export_policy(self, name: str) -> Path:
        """``out/name.*``: :meth:`policy_tensors` and the configuration."""
        meta = {
            "config": self.cfg.as_dict(),
            "obs_dim": self.obs_dim,
            "step": self.env_steps,
            **self.policy_meta(),
            "kind": "policy",
            "selection": "best mean success on the train-eval seeds"
            if name == "best_policy"
            else "final",
        }
        return save_checkpoint(self.out / name, self.policy_tensors(), meta)
