#!/bin/bash
# The train-free install on another Python (make python-versions): create .venv-pyX.Y,
# install auvctl without the train extra (pins from constraints.txt), run a small compare
# and check it reproduces the main .venv's episodes byte for byte.
set -euo pipefail
py=${1:?usage: scripts/check_python.sh PYTHON}
ver=$("$py" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
venv=".venv-py$ver"
"$py" -m venv "$venv"
"$venv/bin/pip" install --quiet -c constraints.txt -e .
args=(compare --methods apf,hdao,rmpc --scenarios static --runs 2 --trajectories 0 --no-progress)
rm -rf "runs/py$ver" runs/py-ref
"$venv/bin/auvctl" "${args[@]}" --out "runs/py$ver" > /dev/null
.venv/bin/auvctl "${args[@]}" --out runs/py-ref > /dev/null
if cmp -s "runs/py$ver/episodes.csv" runs/py-ref/episodes.csv; then
  echo "python $ver: installed without torch; episodes identical to $(.venv/bin/python -V)"
else
  echo "python $ver: episodes differ from $(.venv/bin/python -V)"; exit 1
fi
