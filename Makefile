# Every target works on a fresh machine: it creates .venv and installs the project first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test test-quick test-slow lint format clean sgan-model studies studies-baselines \
	ablation table1 table1-lane table3 ride scaling figures onramp

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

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
# `make test` runs everything (about 4 minutes).
QUICK_TESTS := api bad_input baselines env geometry nnmpc profiles scenarios sgan_rollout \
	simulation tracking units
test-quick: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest -q -n 2 $(QUICK_TESTS:%=tests/test_%.py)

test-slow: $(STAMP)
	$(BIN)/pytest -q -m slow -n 2 || [ $$? -eq 5 ]
	HYPOTHESIS_PROFILE=thorough $(BIN)/pytest -q tests/test_bad_input.py

# The shipped Social-GAN from scratch (about 25 minutes on 2 cores): dataset, training,
# evaluation on the test split; then copies best.pt over the packaged weights.
sgan-model: $(STAMP)
	$(BIN)/training dataset --out data/sgan --scenes 400 --seed 1
	OMP_NUM_THREADS=1 $(BIN)/training train --data data/sgan --out models/sgan --arch compact \
		--epochs 30 --seed 0
	$(BIN)/training eval --model models/sgan/best.pt --data data/sgan/test | tee models/sgan/eval.json
	cp models/sgan/best.pt nnmpc/models/sgan_default.pt

# The closed-loop studies quoted in the README: 20 seeds x 4 presets per predictor, the
# baselines on the same seeds, and the two candidate ablations (constant velocity).
PRESET_LIST := coop-sparse,coop-dense,agg-sparse,agg-dense
studies-baselines: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners game-tree,probabilistic,sumo \
		--runs 20 --workers 2 --out studies/baselines

# The ablation: the paper's method (planner.profile=paper), then one extension after another
# switched on (nnmpc.profiles), up to all of them (= the default); ABLATION_RUNS seeds x 4
# presets each, Social-GAN, into one folder; its report has the ablation table.  The committed
# docs/ablation report was run with ABLATION_RUNS=10 (the configurations that freeze time out
# after 80 s each, so a row of 80 runs takes up to 6 minutes).
ABLATION_RUNS ?= 20
ABLATION_STEPS := variants nudges stop_profile commitment terminal_line road_edge box_gap \
	lateral_buffer margin_cap brake_reference margin_recovery hard_gap standing_buffer \
	predicted_heading
ablation: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --runs $(ABLATION_RUNS) \
		--seed 0 --workers 2 --set planner.profile=paper --out studies/ablation
	add=""; for e in $(ABLATION_STEPS); do add="$${add:+$$add,}$$e"; \
		$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --runs $(ABLATION_RUNS) \
			--seed 0 \
			--workers 2 --set planner.profile=paper --set planner.add=$$add \
			--out studies/ablation || exit 1; \
	done
	$(BIN)/cosim report studies/ablation

studies: $(STAMP)
	$(BIN)/cosim batch --scenarios coop-sparse,coop-dense,agg-sparse,agg-dense --planners nnmpc \
		--runs 20 --workers 2 --out studies/nnmpc-sgan
	$(BIN)/cosim batch --scenarios coop-sparse,coop-dense,agg-sparse,agg-dense --planners nnmpc \
		--runs 20 --workers 2 --out studies/nnmpc-cv --set planner.predictor=cv

# The paper's Table I at its run counts: per preset 100 NNMPC runs (seeds 0-99) and 50 of each
# baseline (seeds 0-49, the same traffic), 800 runs in one folder, then the paper's method as a
# row of its own (planner.profile=paper, 20 runs per preset, seeds 0-19: most of its runs time
# out, 80 s each), the NNMPC with constant velocity instead of the Social-GAN (100 runs per
# preset, the same seeds) and the report; resumable (rerun the same target after an
# interruption).
# docs/table1/ holds the committed result.
table1: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc \
		--runs 100 --seed 0 --workers 2 --out studies/table1
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners game-tree,probabilistic \
		--runs 50 --seed 0 --workers 2 --out studies/table1
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --set planner.profile=paper \
		--runs 20 --seed 0 --workers 2 --out studies/table1
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --set planner.predictor=cv \
		--runs 100 --seed 0 --workers 2 --out studies/table1
	$(BIN)/cosim report studies/table1

# Table I with zone A as the driver's whole lane corridor instead of its own path (the first
# round's default; README, "Zone A").
table1-lane: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc,game-tree,probabilistic \
		--runs 50 --seed 0 --workers 2 --set sim.zone_a=lane --out studies/table1-lane
	$(BIN)/cosim report studies/table1-lane

# The paper's Table III by its protocol: 1x is 0.3 m position std for both localisation and
# perception (both axes; headings as the paper gives), scales 1x, 2x, 5x, one kind at a time,
# NNMPC in agg-dense, with the ego's EKF and without it (the raw fix, as in the paper).
TABLE3_STD := --set sensors.localization_std_lat=0.3 --set sensors.perception_std_lon=0.3 \
	--set sensors.perception_std_lat=0.3
table3: $(STAMP)
	$(BIN)/cosim batch --scenarios agg-dense --planners nnmpc --runs 50 --seed 0 --workers 2 \
		$(TABLE3_STD) --grid sensors.ego_filter=ekf,none --grid sensors.localization_scale=1,2,5 \
		--out studies/table3
	$(BIN)/cosim batch --scenarios agg-dense --planners nnmpc --runs 50 --seed 0 --workers 2 \
		$(TABLE3_STD) --grid sensors.ego_filter=ekf,none --grid sensors.perception_scale=1,2,5 \
		--out studies/table3
	$(BIN)/cosim report studies/table3

# The paper's figures of one run (docs/figures): agg-dense seed 60, the NNMPC with the
# Social-GAN, a merge after 13 s of waiting for a gap; cosim figures picks the planning step 1 s
# before the merge.  plot.png and animation_frame.png (cosim animate --out .png, at 12 s) beside.
figures: $(STAMP)
	$(BIN)/cosim run --scenario agg-dense --seed 60 --out runs/figures --quiet
	$(BIN)/cosim figures runs/figures --out docs/figures
	cp runs/figures/plot.png docs/figures/plot.png
	$(BIN)/cosim animate runs/figures --out docs/figures/animation_frame.png --at 12

# The on-ramp merge (scenario.kind=onramp): the ego on a ramp whose acceleration lane ends
# road.accel_length (100 m) after it joins; 20 seeds x 4 presets, the NNMPC and both baselines.
onramp: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc,game-tree,probabilistic \
		--runs 20 --seed 0 --workers 2 --set scenario.kind=onramp --out studies/onramp
	$(BIN)/cosim report studies/onramp

# The ride and the predictors in closed loop: 20 seeds x 4 presets, Social-GAN and constant
# velocity; the report's ride table has the steering-rate reversals, |d delta/dt| p99 and jerk.
ride: $(STAMP)
	$(BIN)/cosim batch --scenarios $(PRESET_LIST) --planners nnmpc --runs 20 --seed 0 \
		--workers 2 --grid planner.predictor=sgan,cv --out studies/ride
	$(BIN)/cosim report studies/ride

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
