# auvctl: set-up, tests, main job, benchmarks.  `make help` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.auvctl-setup
# torch first and pinned: the CPU build on this machine's disk; a newer torch
# would pull a multi-GB CUDA build
TORCH  := torch==2.13.0

.PHONY: help setup test test-all lint docs compare heldout robustness results bench weights clean python-versions tune ledger confirm

help:
	@echo "make setup     create .venv and install auvctl with pinned dependencies (idempotent)"
	@echo "make test      lint and run the default test suite"
	@echo "make test-all  also the slow tests"
	@echo "make docs      build the documentation site into site/ (strict: a broken link fails)"
	@echo "make compare   the main job: auvctl compare --scenarios all --runs 100 into runs/latest"
	@echo "make heldout   every method under held-out conditions into runs/heldout (~15 min)"
	@echo "make robustness every method under graded faults and sensing into results/robustness"
	@echo "make results   regenerate the committed results/ and the README's reproduction tables"
	@echo "make bench     measure performance into results/bench.json and the tables made from it"
	@echo "make weights   train every learned method (resumable, hours) and ship to models/"
	@echo "make tune      equal-budget Optuna studies of ppo, hdao, capf-td3 (resumable, hours)"
	@echo "make confirm   the confirmatory protocol on sealed episodes into results/confirm"
	@echo "make python-versions  the train-free install on other Pythons (PYTHONS=...)"

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt src/auvctl/_version.py
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -c constraints.txt $(TORCH)
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	@touch $(STAMP)

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# the tests run on every core (pytest-xdist; PYTEST_WORKERS=1 runs them in one process)
PYTEST_WORKERS ?= auto
test: setup lint
	$(VENV)/bin/pytest -n $(PYTEST_WORKERS) --dist worksteal

test-all: setup lint
	$(VENV)/bin/pytest -n $(PYTEST_WORKERS) --dist worksteal -m "slow or not slow"

docs: setup
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

compare: setup
	$(VENV)/bin/auvctl compare --scenarios all --runs 100 --out runs/latest --expect results/episodes.csv

# held-out conditions on a base seed never used before (docs/evaluation.md; exploratory:
# the confirmatory protocol gives every condition its own sealed seed, docs/protocol.md)
HELDOUT_SEED ?= 9001
HELDOUT_RUNS ?= 50
HELDOUT_OUT  ?= runs/heldout
CONDITIONS   := nominal strong-current more-obstacles cmems-scs
heldout: setup
	for c in $(CONDITIONS); do \
	  $(VENV)/bin/auvctl compare --scenarios all --runs $(HELDOUT_RUNS) --seed $(HELDOUT_SEED) \
	    --condition $$c --trajectories 0 --no-progress --out $(HELDOUT_OUT)/$$c || exit 1; \
	done

# the train-free install on other Pythons, checked against .venv's episodes
PYTHONS ?= python3.12 python3.13
python-versions: setup
	for py in $(PYTHONS); do scripts/check_python.sh $$py || exit 1; done

# the robustness tier (docs/robustness.md): every built-in sweep, every method, then the
# seeds of hdao and hdao-dr on the sweeps hdao-dr trains on; resumes
# the folders in ROBUSTNESS_OUT made by the same code and weights (refuses others: remove
# the folder to make it anew). About an hour on 2 cores.
ROBUSTNESS_OUT ?= results/robustness
DR_SWEEPS := current-knowledge,sensing,mismatch,thrust
DR_METHODS = $(subst $(space),$(comma),$(foreach s,$(DR_SEEDS),hdao-seed$(s)) $(foreach s,$(DR_SEEDS),hdao-dr-seed$(s)))
robustness: setup
	$(VENV)/bin/auvctl robustness --out $(ROBUSTNESS_OUT)
	$(VENV)/bin/auvctl robustness --out $(ROBUSTNESS_OUT) --sweeps $(DR_SWEEPS) --methods $(DR_METHODS)

# every learned method with and without the safety layer, on compare's episodes
SHIELD_METHODS = $(subst $(space),$(comma),$(foreach m,$(LEARNED),$(m) $(m)+shield))
# the committed results: main comparison, every training seed on the same episodes
# (across-seed claims), held-out runs, the safety layer on every learned method, Fig. 5 curves of every learned method, README tables
# (results/ is made anew: a folder made by other code is never resumed into; kept are the
# robustness tier (make robustness), the tuning ledger (make tune), the confirmatory runs
# (make confirm) and the benchmarks (make bench))
results: setup
	mkdir -p results && find results -mindepth 1 -maxdepth 1 ! -name robustness ! -name tuning ! -name confirm \
	  ! -name bench.json -exec rm -rf {} +
	$(VENV)/bin/auvctl compare --scenarios all --runs 100 --out results --no-progress
	$(VENV)/bin/auvctl compare --scenarios all --runs 100 --methods seeds --trajectories 0 \
	  --out results/seeds --no-progress
	$(MAKE) heldout HELDOUT_OUT=results/heldout
	$(VENV)/bin/auvctl compare --scenarios all --runs 100 --methods $(SHIELD_METHODS) \
	  --trajectories 0 --out results/shield --no-progress
	for m in $(LEARNED) hdao-dr; do \
	  $(VENV)/bin/auvctl plot curves models/$$m/curves/seed* --out results/fig5_curves_$$m.png || exit 1; \
	done
	$(VENV)/bin/auvctl plot curves $(foreach m,$(PPO_FAMILY),models/$(m)/curves/seed*) \
	  --out results/fig5_curves_ppo_family.png
	$(VENV)/bin/auvctl show results --method hdao --scenario high-speed --run 0 \
	  --out results/episode_hdao_high_speed.gif
	$(VENV)/bin/auvctl report results --readme docs/results.md

# simulator, environment and RMPC figures, recorded under this machine's CPU in
# results/bench.json (other machines' entries kept), then the tables made from it
bench: setup
	$(VENV)/bin/auvctl bench all --out results/bench.json --readme docs/results.md

clean:
	rm -rf $(VENV) runs build site *.egg-info src/*.egg-info

# Train every learned method, five seeds each (resuming what is there), and ship: the
# chosen policy, every seed's own choice (models/METHOD/seeds) and all curves.  About
# 2.5 hours on a 2-core machine (77 min of training, two seeds at a time, then hdao-dr's three
# seeds, 20 min, and shipping);
# interrupt and rerun at will: every run resumes.
PPO_FAMILY := ppo hdao hdao-co hdao-dcpa hdao-tcpa hdao-paper
LEARNED   := $(PPO_FAMILY) capf-td3
SEED_LIST ?= 0 1 2 3 4
# hdao-dr (HDAO with domain randomisation): three seeds shipped
DR_SEEDS  ?= 0 1 2
comma := ,
empty :=
space := $(empty) $(empty)
weights: setup
	for m in $(LEARNED); do \
	  $(VENV)/bin/auvctl train $$m --seeds $(subst $(space),$(comma),$(SEED_LIST)) --resume || exit 1; \
	done
	for m in $(LEARNED); do \
	  $(VENV)/bin/auvctl ship $$m $(foreach s,$(SEED_LIST),runs/train/$$m-seed$(s)) || exit 1; \
	done
	$(VENV)/bin/auvctl train hdao-dr --seeds $(subst $(space),$(comma),$(DR_SEEDS)) --resume
	$(VENV)/bin/auvctl ship hdao-dr $(foreach s,$(DR_SEEDS),runs/train/hdao-dr-seed$(s))

# Equal-budget tuning (docs/tuning.md): the same counted trials for every tuned method, each
# trial sized to about the same CPU time (ppo 6 M env-steps, hdao 5 M, capf-td3 100 k; the
# shares of their training budgets below), round-robin, on the tune-eval seeds; resumes
# from TUNE_STORAGE (a study interrupted anywhere continues; results/tuning/study.db is the
# committed copy a fresh clone resumes from).  Then the ledger in results/tuning.
TUNE_TRIALS  ?= 24
TUNE_FRACTION ?= ppo=0.6,hdao=0.5,capf-td3=0.2
TUNE_STORAGE ?= runs/tune/study.db
TUNE_WORKERS ?= 1
tune: setup
	@test -f $(TUNE_STORAGE) || ! test -f results/tuning/study.db || \
	  { mkdir -p $(dir $(TUNE_STORAGE)) && cp results/tuning/study.db $(TUNE_STORAGE); }
	$(VENV)/bin/auvctl tune ppo,hdao,capf-td3 --trials $(TUNE_TRIALS) --fraction $(TUNE_FRACTION) \
	  --storage $(TUNE_STORAGE) --workers $(TUNE_WORKERS)
	$(MAKE) ledger
ledger: setup
	$(VENV)/bin/auvctl tune --ledger results/tuning --storage $(TUNE_STORAGE) --readme README.md

# The confirmatory protocol (docs/protocol.md): sealed episodes, resumable; every run is
# appended to results/confirm/history.jsonl.  NEW=1 starts a run on new sealed inputs
# (retrained weights, other code): the decided run moves to results/confirm/before/SEED
confirm: setup
	$(VENV)/bin/auvctl confirm --out results/confirm --readme README.md $(if $(WHY),--why "$$WHY") \
	  $(if $(NEW),--new-run)
