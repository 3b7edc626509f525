"""Model mismatch: a plant whose parameters differ from the nominal model's.

The simulated vehicle of an episode may be a perturbed REMUS 100 while every model-based
controller keeps the nominal model (:class:`auvctl.model.AUVModel` as it is).  The
perturbed plant is the same symbolic dynamics with a **plant vector** as an extra input
(:meth:`auvctl.model.AUVModel.plant_sim_step`): the inverse mass matrix and seven factors
and offsets, drawn per episode by :func:`draw_plant` at a relative ``level``:

* ``k_added``: the added-mass matrix ``M_A`` and the coefficients made of added mass alone;
* ``k_damp``: the quadratic drag coefficients;
* ``k_lift``: the combined coefficients (``Y_uv``, ``Z_uw``, ``M_uw``, ``N_uv``, ``Y_ur``,
  ``Z_uq``, ``M_uq``, ``N_ur``: body lift, Munk moment, fin lift and added-mass parts that
  the parameter table sums), scaled as a whole; ``k_fin``: fin effectiveness (the control
  derivatives);
* ``k_mass``: mass and inertia (not the weight: a vehicle is trimmed by weighing it; the
  net buoyancy is perturbed on its own);
* ``d_buoyancy``: buoyancy offset, a share of the net buoyancy ``B - W``;
* ``d_zg``: centre-of-gravity offset below the centre of buoyancy, a share of ``z_G``.

Each factor is ``1 + U(-level, level)``, each offset ``U(-level, level)`` times its
reference.  The inverse mass matrix is computed here by :func:`auvctl.numerics.solve`,
a fixed-order Gauss-Jordan elimination in Python floats (no LAPACK, whose kernels round
differently on different CPUs).  Reasons for the groups and levels: docs/scenarios.md.
"""

from __future__ import annotations

import numpy as np

from auvctl.model.parameters import Parameters
from auvctl.numerics import identity, solve

#: the plant vector after the row-major 6 x 6 inverse mass matrix
PLANT_FACTORS = ("k_added", "k_damp", "k_lift", "k_fin", "k_mass", "d_buoyancy", "d_zg")
N_MINV = 36
N_PLANT = N_MINV + len(PLANT_FACTORS)
(K_ADDED, K_DAMP, K_LIFT, K_FIN, K_MASS, D_BUOYANCY, D_ZG) = (
    N_MINV + i for i in range(len(PLANT_FACTORS))
)

#: hydrodynamic coefficients scaled by each factor (the rest are not perturbed)
GROUPS: dict[int, tuple[str, ...]] = {
    # Prestero's coefficients made of added mass alone
    K_ADDED: (
        "X_wq",
        "X_qq",
        "X_vr",
        "X_rr",
        "Y_wp",
        "Y_pq",
        "Z_vp",
        "Z_rp",
        "M_vp",
        "M_rp",
        "N_wp",
        "N_pq",
    ),
    K_DAMP: ("X_uu", "Y_vv", "Y_rr", "Z_ww", "Z_qq", "K_pp", "M_ww", "M_qq", "N_vv", "N_rr"),
    # combined coefficients (body lift, Munk moment, fin lift and added-mass parts summed
    # in the parameter table), scaled as a whole
    K_LIFT: ("Y_uv", "Z_uw", "M_uw", "N_uv", "Y_ur", "Z_uq", "M_uq", "N_ur"),
    K_FIN: ("Y_uudr", "Z_uuds", "M_uuds", "N_uudr"),
}
GROUP_OF = {name: k for k, names in GROUPS.items() for name in names}


def plant_vector(params: Parameters, factors: dict[int, float]) -> np.ndarray:
    """The plant vector for the given factors and offsets (slot -> value; others nominal)."""
    from auvctl.model.remus100 import mass_matrices

    theta = np.zeros(N_PLANT)
    theta[[K_ADDED, K_DAMP, K_LIFT, K_FIN, K_MASS]] = 1.0
    for k, v in factors.items():
        theta[k] = v
    p = dict(params)
    p["m"] *= theta[K_MASS]
    for name in ("I_xx", "I_yy", "I_zz"):
        p[name] *= theta[K_MASS]
    p["z_G"] += theta[D_ZG]
    m_rb, m_a = mass_matrices(p)  # type: ignore[arg-type]
    m_total = (m_rb + theta[K_ADDED] * m_a).tolist()
    theta[:N_MINV] = np.array(solve(m_total, identity(6))[0]).ravel()
    return theta


def draw_plant(params: Parameters, level: float, rng: np.random.Generator) -> np.ndarray:
    """An episode's plant vector at relative ``level`` (see the module docstring)."""
    u = rng.uniform(-level, level, len(PLANT_FACTORS))
    factors = {K_ADDED: 1 + u[0], K_DAMP: 1 + u[1], K_LIFT: 1 + u[2], K_FIN: 1 + u[3],
               K_MASS: 1 + u[4], D_BUOYANCY: u[5] * (params["B"] - params["W"]),
               D_ZG: u[6] * params["z_G"]}  # fmt: skip
    return plant_vector(params, factors)
