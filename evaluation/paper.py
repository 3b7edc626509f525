"""The HDAO paper's published numbers (Du et al. 2026, Tables 4-6), for side-by-side reports.

Values are (Avoid %, Time s, MinDis m or None for '-', Rud deg); Time, MinDis and Rud are
(mean, std).  Typed from the paper's text; they are the paper's results, not ours.
"""

from __future__ import annotations

Cell = tuple[float, tuple[float, float], tuple[float, float] | None, tuple[float, float]]

TABLE4: dict[str, dict[str, Cell]] = {
    "static": {
        "hdao": (100, (58.2, 1.4), (0.31, 0.02), (59.7, 3.8)),
        "rmpc": (100, (60.9, 2.1), (0.20, 0.03), (338.7, 22.5)),
        "capf-td3": (100, (63.2, 2.8), (0.22, 0.03), (292.4, 24.8)),
    },
    "low-speed": {
        "hdao": (100, (63.7, 1.7), (0.30, 0.02), (65.9, 4.6)),
        "rmpc": (100, (71.9, 3.3), (0.28, 0.04), (589.6, 46.9)),
        "capf-td3": (94, (80.8, 4.5), None, (401.7, 35.9)),
    },
    "high-speed": {
        "hdao": (100, (71.4, 2.3), (0.29, 0.03), (292.8, 19.2)),
        "rmpc": (91, (92.8, 5.6), None, (1101.3, 83.7)),
        "capf-td3": (86, (109.1, 7.1), None, (642.5, 54.2)),
    },
}
TABLE5: dict[str, dict[str, Cell]] = {
    "static": {
        "hdao": (100, (58.7, 1.2), (0.32, 0.02), (60.1, 3.5)),
        "hdao-co": (100, (63.1, 1.5), (0.24, 0.03), (358.5, 8.7)),
        "ppo": (100, (66.2, 1.8), (0.30, 0.02), (158.1, 5.2)),
    },
    "low-speed": {
        "hdao": (100, (64.2, 1.4), (0.31, 0.02), (66.3, 4.1)),
        "hdao-co": (93, (74.5, 2.1), None, (498.3, 12.5)),
        "ppo": (100, (83.7, 2.3), (0.29, 0.03), (172.0, 6.8)),
    },
    "high-speed": {
        "hdao": (100, (71.9, 1.7), (0.28, 0.03), (293.5, 9.8)),
        "hdao-co": (88, (91.0, 2.5), None, (822.1, 15.3)),
        "ppo": (94, (113.4, 3.1), None, (226.0, 7.5)),
    },
}
TABLE6: dict[str, dict[str, Cell]] = {
    "static": {
        "hdao": (100, (58.2, 1.4), (0.31, 0.02), (59.7, 3.8)),
        "hdao-dcpa": (100, (73.1, 3.1), (0.50, 0.04), (228.7, 18.5)),
        "hdao-tcpa": (100, (69.7, 2.8), (0.48, 0.04), (223.6, 17.9)),
    },
    "low-speed": {
        "hdao": (100, (63.7, 1.7), (0.30, 0.02), (65.9, 4.6)),
        "hdao-dcpa": (91, (80.5, 4.2), None, (301.2, 24.3)),
        "hdao-tcpa": (82.5, (83.7, 4.5), None, (231.5, 21.6)),
    },
    "high-speed": {
        "hdao": (100, (71.4, 2.3), (0.29, 0.03), (292.8, 19.2)),
        "hdao-dcpa": (82, (96.9, 5.6), None, (320.4, 26.8)),
        "hdao-tcpa": (80, (94.8, 5.2), None, (311.6, 25.9)),
    },
}
# the paper's HDAO is the reference for both of ours: ``hdao`` (with the smoothness
# regularisation, docs/hdao.md) and ``hdao-paper`` (as the paper describes it)
for _t in (TABLE4,):
    for _cells in _t.values():
        _cells["hdao-paper"] = _cells["hdao"]

TABLES = {
    "table4": (
        "Comparison of HDAO, RMPC and C-APF-TD3 (paper Table 4)",
        ["hdao", "hdao-paper", "hdao+shield", "rmpc", "capf-td3"],
        TABLE4,
    ),
    "table5": (
        "Ablation: HDAO, HDAO-CO and flat PPO (paper Table 5)",
        ["hdao", "hdao-co", "ppo"],
        TABLE5,
    ),
    "table6": (
        "CTI against DCPA and TCPA inside HDAO (paper Table 6)",
        ["hdao", "hdao-dcpa", "hdao-tcpa"],
        TABLE6,
    ),
}
LABELS = {
    "hdao": "HDAO",
    "rmpc": "RMPC",
    "capf-td3": "C-APF-TD3",
    "hdao-co": "HDAO-CO",
    "ppo": "PPO",
    "hdao-dcpa": "HDAO-DCPA",
    "hdao-tcpa": "HDAO-TCPA",
    "hdao-paper": "HDAO (paper)",
    "hdao-dr": "HDAO (DR)",
    "hdao+shield": "HDAO + safety layer",
    "apf": "APF",
}
SCENARIO_LABELS = {"static": "Static", "low-speed": "Low-speed", "high-speed": "High-speed"}
