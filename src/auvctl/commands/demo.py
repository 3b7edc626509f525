"""``auvctl demo``: a short built-in run of the shared model (turning circles)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from auvctl.errors import UserError
from auvctl.figures import save_figure


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("--out", default="runs/latest", help="folder for the CSV and figure")
    return run


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auvctl.model import AUVModel, remus100_parameters
    from auvctl.sim.manoeuvres import turning_circle

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {out}: {exc.strerror}") from None
    model = AUVModel(remus100_parameters(B=299.0))  # neutrally buoyant, as Prestero's runs
    fig, ax = plt.subplots(figsize=(5, 5))
    rows = []
    print("REMUS 100 turning circles (W = B, thrust 3.86 N, u0 = 1.54 m/s, 60 s)")
    for rudder in (4.0, 10.0, -10.0):
        tc = turning_circle(model, rudder)
        print(
            f"  rudder {rudder:+5.1f} deg: yaw rate {tc.yaw_rate_deg_s:+6.2f} deg/s, "
            f"diameter {tc.diameter_m:5.1f} m (a circle fitted to the track; 2 u / |r| gives "
            f"{tc.diameter_kinematic_m:4.1f} m), roll {tc.roll_deg:+5.2f} deg, "
            f"speed {tc.speed_m_s:4.2f} m/s"
        )
        ax.plot(tc.x[:, 1], tc.x[:, 0], label=f"rudder {rudder:+.0f} deg")
        rows.append([rudder, tc.yaw_rate_deg_s, tc.diameter_m, tc.diameter_kinematic_m,
                     tc.roll_deg, tc.speed_m_s])  # fmt: skip
    ax.set_xlabel("East y (m)")
    ax.set_ylabel("North x (m)")
    ax.set_aspect("equal")
    ax.legend()
    ax.set_title("REMUS 100 turning circles (auvctl demo)")
    fig.tight_layout()
    save_figure(fig, out / "turning_circles")
    np.savetxt(
        out / "turning_circles.csv",
        np.array(rows),
        delimiter=",",
        fmt="%.6g",
        header="rudder_deg,yaw_rate_deg_s,diameter_m,diameter_kinematic_m,roll_deg,speed_m_s",
        comments="",
    )
    print(f"wrote {out}/turning_circles.csv, .png, .pdf")
    return 0
