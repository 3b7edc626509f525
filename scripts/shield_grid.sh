#!/usr/bin/env bash
# The safety-layer settings of docs/training.md ("A safety layer"), on development seeds
# only (compare --seed 777 and 778; never compare's 2026 or the held-out 9001):
#   bash scripts/shield_grid.sh [OUT]      (OUT: runs/shield-grid; about 3 minutes on 2 cores)
# prints one row per setting: the pooled 200 episodes per scenario of hdao+shield.
set -euo pipefail
OUT=${1:-runs/shield-grid}
AUVCTL=${AUVCTL:-.venv/bin/auvctl}
PY=${PY:-.venv/bin/python}
declare -A GRID=(
  [cti0.5]="engage_cti=0.5 clearance=0 boundary_margin=null"
  [cti0.3]="engage_cti=0.3 clearance=0 boundary_margin=null"
  [cpa3-8s]="clearance=3 look_ahead=8 boundary_margin=null"
  [cpa3-5s]="clearance=3 boundary_margin=null"
  [cpa2.5-5s]="clearance=2.5 boundary_margin=null"
  [default]=""
  [cpa3-5s-box1]="clearance=3"
  [look4]="look_ahead=4"
  [look6]="look_ahead=6"
  [box3]="boundary_margin=3"
  [hold1]="hold=1"
)
ORDER="cti0.5 cti0.3 cpa3-8s cpa3-5s cpa2.5-5s default cpa3-5s-box1 look4 look6 box3 hold1"
for name in $ORDER; do
  opts=()
  for kv in ${GRID[$name]}; do opts+=(--method-option "hdao+shield.$kv"); done
  for seed in 777 778; do
    "$AUVCTL" compare --methods hdao+shield --seed "$seed" --runs 100 --trajectories 0 \
      --no-progress --out "$OUT/$name-$seed" "${opts[@]}" >/dev/null
  done
  row=$("$PY" scripts/shield_table.py "$OUT/$name-777" "$OUT/$name-778" | tail -1)
  echo "| $name: ${GRID[$name]:-(defaults)} ${row#| hdao+shield }"
done
