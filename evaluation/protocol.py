"""The confirmatory protocol: its file (``protocol.toml`` beside this module), checked, and
the sealed base seed of its episodes.

The base seed is derived, never chosen (docs/protocol.md)::

    text = "auvctl-confirm\\n" + code + "\\n" + weights + "\\n" + protocol
    seed = 2**59 | int(sha256(text)[:15], 16)

``code`` is the episode code's fingerprint (:func:`auvctl.evaluation.fingerprint.code_fingerprint`),
``weights`` the digest of every shipped tensor and its sidecar (``models/*/policy.*`` and
``models/*/seeds/*/policy.*``, :func:`weights_digest`) and ``protocol`` the SHA-256 of the
protocol file.  Nobody can know the seed before all three are frozen, and a change to any
of them gives new episodes.  Bit 59 is always set: no command line takes a base seed that
large (:mod:`auvctl.evaluation.seed_ranges`), so only ``auvctl confirm`` reaches these
episodes; every held-out condition gets its own base seed, derived from the sealed one and
the condition's name the same way.
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auvctl.evaluation.seed_ranges import SEALED_MIN

PROTOCOL_FILE = Path(__file__).with_name("protocol.toml")
KINDS = ("superiority", "noninferiority", "at-least")
METRICS = ("success", "rud_tv_deg", "time_s")
SCENARIOS = ("static", "low-speed", "high-speed")


@dataclass(frozen=True)
class Hypothesis:
    """One claim: ``a`` against each of ``b`` (or a value), on ``metric``."""

    id: str
    claim: str
    where: str
    family: str
    kind: str
    metric: str
    a: str
    b: tuple[str, ...] = ()
    value: float | None = None
    scenarios: tuple[str, ...] = SCENARIOS
    conditions: tuple[str, ...] = ("nominal",)


@dataclass(frozen=True)
class Protocol:
    """The protocol file, checked."""

    alpha: float
    power_target: float
    episodes: int
    heldout_episodes: int
    margins: dict[str, float]
    seeded: tuple[str, ...]
    fixed: tuple[str, ...]
    heldout_methods: tuple[str, ...]
    conditions: tuple[str, ...]
    min_seeds: int
    hypotheses: tuple[Hypothesis, ...]
    digest: str

    def methods(self) -> tuple[str, ...]:
        return self.seeded + self.fixed


def _hypothesis(d: dict[str, Any], known: set[str], conditions: tuple[str, ...]) -> Hypothesis:
    h = Hypothesis(
        id=str(d["id"]), claim=str(d["claim"]), where=str(d["where"]),
        family=str(d["family"]), kind=str(d["kind"]), metric=str(d["metric"]),
        a=str(d["a"]), b=tuple(d.get("b", ())),
        value=None if d.get("value") is None else float(d["value"]),
        scenarios=tuple(d.get("scenarios", SCENARIOS)),
        conditions=tuple(d.get("conditions", ("nominal",))),
    )  # fmt: skip
    problems = []
    if h.kind not in KINDS:
        problems.append(f"kind {h.kind!r} (use {', '.join(KINDS)})")
    if h.metric not in METRICS:
        problems.append(f"metric {h.metric!r} (use {', '.join(METRICS)})")
    if (h.kind == "at-least") != (h.value is not None) or (h.kind == "at-least") == bool(h.b):
        problems.append("at-least takes a value and no b; the other kinds take b")
    for m in (h.a, *h.b):
        if m not in known:
            problems.append(f"method {m!r} is not in [methods]")
    problems += [f"scenario {s!r}" for s in h.scenarios if s not in SCENARIOS]
    problems += [f"condition {c!r}" for c in h.conditions if c not in conditions]
    if problems:
        raise ValueError(f"protocol hypothesis {h.id}: {'; '.join(problems)}")
    return h


def load_protocol(path: Path = PROTOCOL_FILE) -> Protocol:
    """The protocol in ``path``, checked (ValueError names the first problem)."""
    raw = path.read_bytes()
    d = tomllib.loads(raw.decode())
    m = d["methods"]
    seeded, fixed = tuple(m["seeded"]), tuple(m["fixed"])
    conditions = tuple(m["conditions"])
    hyps = tuple(_hypothesis(h, set(seeded + fixed), conditions) for h in d["hypothesis"])
    ids = [h.id for h in hyps]
    if len(set(ids)) != len(ids):
        raise ValueError("protocol: hypothesis ids must be unique")
    for h in hyps:
        if any(c != "nominal" for c in h.conditions) and h.a not in m["heldout"]:
            raise ValueError(f"protocol hypothesis {h.id}: {h.a} is not run held-out")
    p = Protocol(
        alpha=float(d["alpha"]), power_target=float(d["power_target"]),
        episodes=int(d["episodes"]["nominal"]), heldout_episodes=int(d["episodes"]["heldout"]),
        margins={k: float(v) for k, v in d["margins"].items()},
        seeded=seeded, fixed=fixed, heldout_methods=tuple(m["heldout"]),
        conditions=conditions, min_seeds=int(m["min_seeds"]), hypotheses=hyps,
        digest=hashlib.sha256(raw).hexdigest(),
    )  # fmt: skip
    if d.get("correction") != "holm" or not 0 < p.alpha < 1:
        raise ValueError("protocol: alpha in (0, 1) with correction = holm")
    if set(p.margins) != set(METRICS):
        raise ValueError(f"protocol: [margins] gives {', '.join(METRICS)}")
    return p


def shipped_tensor_files(models: Path) -> list[Path]:
    """Every shipped policy file: ``models/*/policy.*`` and ``models/*/seeds/*/policy.*``."""
    files = [*models.glob("*/policy.*"), *models.glob("*/seeds/*/policy.*")]
    return sorted(f for f in files if f.suffix in (".safetensors", ".json"))


def weights_digest(models: Path) -> str:
    """SHA-256 over the relative path and SHA-256 of every shipped policy file."""
    h = hashlib.sha256()
    for f in shipped_tensor_files(models):
        h.update(f"{f.relative_to(models).as_posix()}\n".encode())
        h.update(hashlib.sha256(f.read_bytes()).hexdigest().encode() + b"\n")
    return h.hexdigest()


def sealed_seed(code: str, weights: str, protocol: str) -> int:
    """The confirmatory base seed of these inputs (60 bits, bit 59 set)."""
    text = f"auvctl-confirm\n{code}\n{weights}\n{protocol}"
    return SEALED_MIN | int(hashlib.sha256(text.encode()).hexdigest()[:15], 16)


def condition_seed(base: int, condition: str) -> int:
    """The base seed of one held-out condition's episodes (nominal: the sealed seed)."""
    if condition == "nominal":
        return base
    return SEALED_MIN | int(hashlib.sha256(f"{base}\n{condition}".encode()).hexdigest()[:15], 16)


def sealed_inputs(models: Path, protocol_path: Path = PROTOCOL_FILE) -> dict[str, Any]:
    """The three frozen inputs and the seed they give."""
    from auvctl.evaluation.fingerprint import code_fingerprint

    code = code_fingerprint()
    weights = weights_digest(models)
    proto = hashlib.sha256(protocol_path.read_bytes()).hexdigest()
    return {"code_fingerprint": code, "weights_digest": weights, "protocol_digest": proto,
            "seed": sealed_seed(code, weights, proto)}  # fmt: skip
