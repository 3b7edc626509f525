"""``auvctl simulate``: open-loop run with constant inputs, written as CSV."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from auvctl.errors import UserError

COLUMNS = ("t", "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


MAX_DT = 1.0  # s: the RK4 step stays accurate and stable well below this
MAX_STEPS = 1_000_000  # output rows (about 28 h at dt = 0.1 s)
MAX_U0 = 3.0  # m/s: REMUS 100's top speed is about 2.6 m/s


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("--thrust", type=float, required=True, help="propeller thrust (N)")
    sp.add_argument(
        "--rudder", type=float, required=True, help="rudder angle (deg); positive turns to port"
    )
    sp.add_argument(
        "--stern",
        type=float,
        required=True,
        help="stern-plane angle (deg); positive pitches the nose down",
    )
    sp.add_argument("--duration", type=float, required=True, help="simulated time (s)")
    sp.add_argument("--dt", type=float, default=0.1, help="output and integration step (s)")
    sp.add_argument("--u0", type=float, default=0.0, help="initial surge speed (m/s)")
    sp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a model parameter by its thesis symbol, e.g. B=299",
    )
    sp.add_argument("--out", required=True, help="CSV file to write")
    return run


def run(args: argparse.Namespace) -> int:
    from auvctl.model import AUVModel, initial_state, parse_overrides, remus100_parameters
    from auvctl.model.parameters import UnknownParameterError
    from auvctl.sim import STATUS_OK, STATUS_TEXT, Simulator

    for name in ("thrust", "rudder", "stern", "duration", "dt", "u0"):
        if not math.isfinite(getattr(args, name)):
            raise UserError(f"--{name} must be a finite number")
    if args.duration <= 0:
        raise UserError("--duration must be positive (s)")
    if args.dt <= 0 or args.dt > min(args.duration, MAX_DT):
        raise UserError(
            f"--dt must be positive, at most {MAX_DT:g} s and not longer than --duration (s)"
        )
    if args.duration / args.dt > MAX_STEPS:
        raise UserError(
            f"--duration / --dt is {args.duration / args.dt:.3g} steps; at most {MAX_STEPS:,} "
            "(a longer --dt or a shorter --duration)"
        )
    if not 0.0 <= args.u0 <= MAX_U0:
        raise UserError(f"--u0 must be between 0 and {MAX_U0:g} m/s (initial surge speed)")
    try:
        params = remus100_parameters(**parse_overrides(args.set))
    except (UnknownParameterError, ValueError) as exc:
        raise UserError(str(exc)) from None
    lim = math.degrees(params["delta_max"])
    for name in ("rudder", "stern"):
        if abs(getattr(args, name)) > lim + 1e-12:
            raise UserError(
                f"--{name} {getattr(args, name):g} deg exceeds the fin limit of "
                f"+-{lim:.4g} deg (raise it with --set delta_max=RAD)"
            )
    if not params["thrust_min"] <= args.thrust <= params["thrust_max"]:
        raise UserError(
            f"--thrust {args.thrust:g} N is outside [{params['thrust_min']:g}, "
            f"{params['thrust_max']:g}] N (change with --set thrust_max=N)"
        )
    out = Path(args.out)
    if out.is_dir():
        raise UserError(f"--out {out} is a folder; give a file name such as run.csv")
    if not out.parent.exists():
        raise UserError(f"folder {out.parent} does not exist")

    sim = Simulator(AUVModel(params), n=1, dt=args.dt)
    u = np.array([args.thrust, math.radians(args.rudder), math.radians(args.stern)])
    # start with the fins already at the commanded angle: constant inputs, no slew transient
    sim.reset(initial_state(u0=args.u0), u0=u)
    n_steps = round(args.duration / args.dt)
    rows = np.empty((n_steps + 1, len(COLUMNS)))
    rows[0, 0], rows[0, 1:] = 0.0, sim.x[0]
    k_end = n_steps
    for k in range(1, n_steps + 1):
        x, status = sim.step(u)
        if status[0] != STATUS_OK:
            k_end = k - 1
            import sys

            sys.stderr.write(
                f"auvctl simulate: stopped at t = {k * args.dt:.3f} s: "
                f"{STATUS_TEXT[int(status[0])]}\n"
            )
            break
        rows[k, 0], rows[k, 1:] = round(k * args.dt, 9), x[0]
    try:
        np.savetxt(
            out,
            rows[: k_end + 1],
            delimiter=",",
            header=",".join(COLUMNS),
            comments="",
            fmt="%.17g",
        )
    except OSError as exc:
        raise UserError(f"cannot write {out}: {exc.strerror}") from None
    return 0 if k_end == n_steps else 1
