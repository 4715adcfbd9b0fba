# Every target works on a fresh machine: it creates .venv and installs the project first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test test-quick test-slow lint format clean sgan-model sgan-paper-model studies studies-baselines \
	ablation table1 table1-eval paper-profile calibration table1-design table1-lane table3 table3-raw eps0-sweep headway-reading ride scaling figures onramp \
	env-compare ppo-policy real-networks bench

$(STAMP): pyproject.toml
	@echo "make install: a virtual environment in $(VENV) with the project and its dependencies"
	@echo "  (torch, SUMO, CasADi, ...: a few minutes and about 2 GB the first time)"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --progress-bar on -e '.[dev]'
	touch $(STAMP)
	@echo "make install: done ($(BIN)/cosim, $(BIN)/training)"

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/cosim run --scenario agg-dense --planner nnmpc --seed 1 --out runs/demo --animate
	$(BIN)/cosim figures runs/demo > /dev/null
	@echo "demo (the NNMPC with the Social-GAN, agg-dense seed 1): $(CURDIR)/runs/demo"
	@echo "  plot: runs/demo/plot.png; animation: runs/demo/run.mp4; the paper's figures:"
	@echo "  runs/demo/prediction_error.png, predictions.png, planned_vs_executed.png, candidates.png"

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/pytest -q -n 2 || [ $$? -eq 5 ]

# The inner loop (about 40 s on 2 cores): units, geometry, the planner's parts, one run per API;
# `make test` runs everything but the slow-marked checks (about 6 minutes).
QUICK_TESTS := api bad_input baselines env geometry nnmpc profiles scenarios sgan_rollout \
	simulation tracking units
test-quick: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest -q -n 2 $(QUICK_TESTS:%=tests/test_%.py)

test-slow: $(STAMP)
	$(BIN)/pytest -q -m slow -n 2 || [ $$? -eq 5 ]
	HYPOTHESIS_PROFILE=thorough $(BIN)/pytest -q tests/test_bad_input.py

# The shipped Social-GAN from scratch (about 7 minutes on a quiet 2-core machine): dataset of
# tracked positions, training on 2 threads, evaluation on the test split; then copies best.pt
# over the packaged weights.
sgan-model: $(STAMP)
	$(BIN)/training dataset --out data/sgan --scenes 400 --seed 1
	$(BIN)/training train --data data/sgan --out models/sgan --arch compact --epochs 30 --seed 0
	$(BIN)/training eval --model models/sgan/best.pt --data data/sgan/test | tee models/sgan/eval.json
	cp models/sgan/best.pt nnmpc/models/sgan_default.pt

# The paper-size Social-GAN (--arch paper: the layer sizes of the paper's table, 906 k generator
# parameters), on the same dataset, trained until 10 epochs bring no better validation figure
# (at most 100; about 6 minutes an epoch on one thread, 10 on two under load). Its training
# folder is committed (training/checkpoints/sgan_paper: last.pt, best.pt, history.json,
# curve.png), so the target resumes where the last session stopped; shipped as
# nnmpc/models/sgan_paper_size.pt (planner.model=paper-size, the paper profile's network): its
# epoch 38, the best of 40 (stopped by hand on a plateau, 8 epochs before the patience ran out).
SGAN_PAPER_EPOCHS ?= 100
sgan-paper-model: $(STAMP)
	test -d data/sgan || $(BIN)/training dataset --out data/sgan --scenes 400 --seed 1
	$(BIN)/training train --data data/sgan --out training/checkpoints/sgan_paper --arch paper \
		--epochs $(SGAN_PAPER_EPOCHS) --patience 10 --seed 0
	$(BIN)/training eval --model training/checkpoints/sgan_paper/best.pt --data data/sgan/test \
		| tee training/checkpoints/sgan_paper/eval.json
	cp training/checkpoints/sgan_paper/best.pt nnmpc/models/sgan_paper_size.pt

# The closed-loop studies quoted in the README: 20 seeds x 4 presets per predictor, the
# baselines on the same seeds, and the two candidate ablations (constant velocity).
PRESET_LIST := coop-sparse,coop-dense,agg-sparse,agg-dense
studies-baselines: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners game-tree,probabilistic,game-tree-rule,probabilistic-rule,sumo \
		--runs 20 --workers 2 --out studies/baselines

# The ablation: the paper's method (planner.profile=paper), the paper's method with one of our
# extensions switched on (nnmpc.profiles), for each extension, and all of them (= the default),
# each ABLATION_RUNS seeds x 4 presets, Social-GAN, into one folder; its report compares every
# row with the paper's method, paired by seed.  docs/ablation was run with ABLATION_RUNS=10.
ABLATION_RUNS ?= 10
ABLATION_STEPS := preview_tracker compact_network many_vehicles actuator_rollouts paired_prediction \
	discount applied_rate variants nudges stop_profile commitment merge_first gentle_speed \
	keep_planning terminal_line box_gap lateral_buffer margin_cap brake_reference margin_recovery \
	hard_gap standing_buffer predicted_heading
ABLATION_BATCH = $(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc \
	--runs $(ABLATION_RUNS) --seed 0 --workers 2 --out studies/ablation
ablation: $(STAMP)
	$(ABLATION_BATCH) --set planner.profile=paper
	for e in $(ABLATION_STEPS); do \
		$(ABLATION_BATCH) --set planner.profile=paper --set planner.add=$$e || exit 1; \
	done
	$(ABLATION_BATCH) --set planner.profile=paper-algorithm
	$(ABLATION_BATCH) --set planner.profile=extended
	$(BIN)/cosim report studies/ablation

studies: $(STAMP)
	$(BIN)/cosim batch --scenarios coop-sparse,coop-dense,agg-sparse,agg-dense --planners nnmpc \
		--runs 20 --workers 2 --out studies/nnmpc-sgan
	$(BIN)/cosim batch --scenarios coop-sparse,coop-dense,agg-sparse,agg-dense --planners nnmpc \
		--runs 20 --workers 2 --out studies/nnmpc-cv --set planner.predictor=cv

# The seed protocol (docs/results.md, "Seeds"): planners are compared on the evaluation seeds
# only, EVAL_RUNS per preset from EVAL_SEED, which no design work has looked at.  Whoever traces
# or tunes on one of them makes it a design seed: then draw a fresh set (EVAL_SEED=...).
EVAL_SEED ?= 2000000
EVAL_RUNS ?= 100
EVAL = --runs $(EVAL_RUNS) --seed $(EVAL_SEED) --workers 2

# The paper's Table I on the evaluation seeds, every planner on the same seeds: per preset the
# NNMPC and the baselines' decision rules on its candidates, each with the default (extended)
# profile and with the paper's (planner.profile=paper: the NNMPC as Algorithm 1 writes it, the
# rules on its candidates and safety rules), the paper's two baselines as their sources
# describe them (game-tree, probabilistic), then the NNMPC with constant velocity instead of
# the Social-GAN and the PPO baseline; the report compares them paired by seed (Wilcoxon
# signed-rank, Holm-adjusted), with SUMO's safety measures.  4000 runs, resumable (rerun the same target after an
# interruption).  docs/table1/ holds the committed result.
table1: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) \
		--planners nnmpc,game-tree-rule,probabilistic-rule $(EVAL) \
		--grid planner.profile=extended,paper --out studies/table1
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners game-tree,probabilistic $(EVAL) \
		--out studies/table1
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --set planner.profile=extended \
		--set planner.predictor=cv $(EVAL) --out studies/table1
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners ppo $(EVAL) --out studies/table1
	$(BIN)/cosim report studies/table1

# The paper's whole configuration (planner.profile=paper) on the evaluation seeds, with the
# paper-size network swapped for the compact one (planner.add=compact_network), beside the
# default NNMPC: success and collisions per preset, paired comparisons, the real-time prediction
# error (Fig. 9) and the gap merged into.
paper-profile: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc $(EVAL) \
		--set planner.profile=paper --out studies/paper-profile
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc $(EVAL) \
		--set planner.profile=paper --set planner.add=compact_network --out studies/paper-profile
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc $(EVAL) \
		--set planner.profile=extended --out studies/paper-profile
	$(BIN)/cosim report studies/paper-profile

# What makes the completion times rise with density (design seeds, reported, not tuned): the
# default NNMPC with the ego starting farther from and nearer to the broken car, faster
# target-lane traffic, and without the settled start (the filters and the predictor's
# histories wait for their first observations).
CALIBRATION = $(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --runs 10 --seed 0 \
	--workers 2 --out studies/calibration
calibration: $(STAMP)
	$(CALIBRATION)
	$(CALIBRATION) --grid scenario.ego_gap=20,45
	$(CALIBRATION) --set traffic.speed=5 --set traffic.desired_speed_min=4 \
		--set traffic.desired_speed_max=7
	$(CALIBRATION) --set sensors.settled_start=false
	$(BIN)/cosim report studies/calibration

# The same as table1, under the name the seed protocol gives it.
table1-eval: table1

# Table I on design seeds 0-99 (the seeds this round's planner was traced on, and Table I's
# until it moved to the evaluation seeds): for design work only, never for a claim.
table1-design: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc,game-tree,probabilistic \
		--runs 100 --seed 0 --workers 2 --out studies/table1-design
	$(BIN)/cosim report studies/table1-design

# The other reading of the test drivers' IDM time headway: Table II's U(1, 2) s for every
# preset (traffic.headway=1.5, traffic.headway_spread=1/3) instead of U(0.8 h, 1.2 h) around
# the preset's headway h (1.75 s sparse, 0.875 s dense); 20 seeds per preset, both profiles.
headway-reading: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --runs 20 --seed 0 \
		--workers 2 --set traffic.headway=1.5 --set traffic.headway_spread=0.3333333333 \
		--grid planner.profile=extended,paper --out studies/headway-reading
	$(BIN)/cosim report studies/headway-reading

# The paper profile's default buffer eps_0, chosen by this sweep (docs/results.md): 10 seeds
# per preset (100-109, none of Table I's) at eps_0 = 0.3, 0.5 and 1 m, in every direction.
eps0-sweep: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --runs 10 --seed 100 \
		--workers 2 --set planner.profile=paper --grid planner.eps0=0.3,0.5,1.0 --out studies/eps0
	$(BIN)/cosim report studies/eps0

# Table I with zone A as the driver's whole lane corridor instead of its own path (the first
# round's default; README, "Zone A").
table1-lane: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc,game-tree,probabilistic \
		--runs 50 --seed 0 --workers 2 --set sim.zone_a=lane --out studies/table1-lane
	$(BIN)/cosim report studies/table1-lane

# The paper's Table III by its protocol: 1x is 0.3 m position std for both localisation and
# perception (both axes; headings as the paper gives), scales 1x, 2x, 5x, one kind at a time
# with the other switched off (scale 0), TABLE3_RUNS runs per cell (the paper: 20), NNMPC in
# agg-dense with the ego's EKF, for the paper's method and for the default profile.
TABLE3_RUNS ?= 20
TABLE3 = $(BIN)/cosim batch --scenarios agg-dense --planners nnmpc --runs $(TABLE3_RUNS) --seed 0 \
	--workers 2 --set sensors.localization_std_lat=0.3 --set sensors.perception_std_lon=0.3 \
	--set sensors.perception_std_lat=0.3 --grid planner.profile=paper,extended --out studies/table3
table3: $(STAMP)
	$(TABLE3) --set sensors.perception_scale=0 --grid sensors.localization_scale=1,2,5
	$(TABLE3) --set sensors.localization_scale=0 --grid sensors.perception_scale=1,2,5
	$(BIN)/cosim report studies/table3

# Our stress case (not the paper's setting, which filtered the ego's pose): the ego's raw fix
# handed to planner and trackers (sensors.ego_filter=none), the localisation grid as table3's.
table3-raw: $(STAMP)
	$(TABLE3) --set sensors.ego_filter=none --set sensors.perception_scale=0 \
		--grid sensors.localization_scale=1,2,5
	$(BIN)/cosim report studies/table3

# The PPO baseline (--planner ppo) from scratch: behaviour cloning of PPO_DEMOS episodes of the
# gap rule, then PPO_STEPS decisions of PPO on 2 environments in the learning world; the shipped
# policy and its learning curve (docs/ppo_curve.png).
PPO_STEPS ?= 50000
PPO_DEMOS ?= 400
ppo-policy: $(STAMP)
	$(BIN)/training ppo --out models/ppo --demos $(PPO_DEMOS) --steps $(PPO_STEPS) --envs 2 --seed 0
	cp models/ppo/policy.zip cosim/models/ppo_lanechange.zip
	cp models/ppo/curve.png docs/ppo_curve.png

# The learning environment beside HighwayEnv's merge-v0 (random actions, one core, five rounds
# of 60 simulated seconds each): docs/env_speed.png and docs/env_speed.json.
env-compare: $(STAMP)
	$(BIN)/pip install --quiet -e '.[compare]'
	$(BIN)/python -m cosim.studies.env_compare --out docs/env_speed.png | tee docs/env_speed.json

# The paper's figures of one run (docs/figures): agg-dense seed 60, the NNMPC with the
# Social-GAN, a merge at 12.8 s after waiting for a gap; cosim figures picks the planning step 1 s
# before the merge.  plot.png and animation_frame.png (cosim animate --out .png, at 11 s) beside.
figures: $(STAMP)
	$(BIN)/cosim run --scenario agg-dense --seed 60 --out runs/figures --quiet
	$(BIN)/cosim figures runs/figures --out docs/figures
	cp runs/figures/plot.png docs/figures/plot.png
	$(BIN)/cosim animate runs/figures --out docs/figures/animation_frame.png --at 11

# The on-ramp merge (scenario.kind=onramp) on the evaluation seeds: the ego on a ramp whose
# acceleration lane ends road.accel_length (100 m) after it joins; the NNMPC and both baselines,
# EVAL_RUNS seeds x 4 presets, paired by seed.
onramp: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc,game-tree,probabilistic \
		$(EVAL) --set scenario.kind=onramp --out studies/onramp
	$(BIN)/cosim report studies/onramp

# The ride and the predictors in closed loop: 20 seeds x 4 presets, Social-GAN and constant
# velocity; the report's ride table has the steering-rate reversals, |d delta/dt| p99 and jerk.
ride: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --runs 20 --seed 0 \
		--workers 2 --grid planner.predictor=sgan,cv --out studies/ride
	$(BIN)/cosim report studies/ride

# Real networks: the closures of docs/results.md ("Real networks") on the third-party networks
# in tests/data/nets (sources and licences in its SOURCES.md), the NNMPC and SUMO's own driver,
# seeds 1-3 each (design seeds: no planner is compared with another here).
REAL_NETS := ramp_merge_2lane:merging_0:190 ramp_merge_2lane:incoming_0:130 \
	us101_weave:gneE0_1:150 straight_3lane:E1.88_0:40 merge_exit_3lane:E0_1:120 \
	wide_junction:b_0:5 custom_lengths:e1_0:200
real-networks: $(STAMP)
	for c in $(REAL_NETS); do \
		net=$${c%%:*}; rest=$${c#*:}; lane=$${rest%%:*}; pos=$${rest#*:}; \
		$(BIN)/cosim batch --net tests/data/nets/$$net.net.xml --closed-lane=$$lane \
			--closure-pos $$pos --planners nnmpc,sumo --runs 3 --seed 1 --workers 2 \
			--out studies/real-networks || exit 1; \
	done
	$(BIN)/cosim report studies/real-networks

# cosim bench --json into docs/bench.json (the speed figures of README and docs/results.md):
# run it on a quiet machine, nothing else running.
bench: $(STAMP)
	$(BIN)/cosim bench --json | tee docs/bench.json

# Batch scaling: the same 40 runs on 1 and on 2 workers (compare the two wall times).
scaling: $(STAMP)
	rm -rf studies/scaling-1 studies/scaling-2
	for w in 1 2; do \
		start=$$(date +%s); \
		$(BIN)/cosim batch --scenarios agg-sparse,agg-dense --planners nnmpc --runs 20 \
			--workers $$w --out studies/scaling-$$w > /dev/null || exit 1; \
		echo "$$w worker(s): $$(( $$(date +%s) - start )) s"; \
	done

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) runs .pytest_cache
