"""Named scenarios: the paper's four test presets and the training family."""

from __future__ import annotations

import dataclasses

import numpy as np

from sumo_scenarios.spec import RoadSpec, ScenarioSpec, TrafficSpec

SPARSE_GAP = 10.0  # [m] mean initial bumper-to-bumper gap, sparse presets
SPARSE_HEADWAY = 1.75  # [s]
DENSE_GAP = 7.75  # [m] dense presets
DENSE_HEADWAY = 0.875  # [s]

_COOPERATIVE = {"eta_c_min": 0.6, "eta_c_max": 1.0}
_AGGRESSIVE = {"eta_c_min": 0.0, "eta_c_max": 0.0}
_SPARSE = {"mean_gap": SPARSE_GAP, "headway": SPARSE_HEADWAY}
_DENSE = {"mean_gap": DENSE_GAP, "headway": DENSE_HEADWAY}

PRESETS: dict[str, ScenarioSpec] = {
    name: ScenarioSpec(name=name, traffic=TrafficSpec(**density, **coop))
    for name, density, coop in (
        ("coop-sparse", _SPARSE, _COOPERATIVE),
        ("coop-dense", _DENSE, _COOPERATIVE),
        ("agg-sparse", _SPARSE, _AGGRESSIVE),
        ("agg-dense", _DENSE, _AGGRESSIVE),
    )
}

PRESET_DESCRIPTIONS = {
    "coop-sparse": "sparse target lane (gap 10.0 m, headway 1.75 s), eta_c ~ U(0.6, 1)",
    "coop-dense": "dense target lane (gap 7.75 m, headway 0.875 s), eta_c ~ U(0.6, 1)",
    "agg-sparse": "sparse target lane (gap 10.0 m, headway 1.75 s), eta_c = 0",
    "agg-dense": "dense target lane (gap 7.75 m, headway 0.875 s), eta_c = 0",
    "training": "training family: free flow to dense, eta_c ~ U(0, 1), closed-lane traffic "
    "merging by itself, several closure positions (scene drawn from the seed)",
}

TRAINING_GAP_RANGE = (DENSE_GAP, 40.0)  # [m] free flow to dense


def training_scene(seed: int) -> ScenarioSpec:
    """One scene of the training family, drawn from ``seed``.

    Free flow to dense (mean gap log-uniform over ``TRAINING_GAP_RANGE``), eta_c ~ U(0, 1),
    IDM time headway ~ U(1, 2) (the paper's Table II), vehicles in the closed lane merging by
    themselves, open-lane drivers allowed to change lanes, closure between 120 and 220 m.
    """
    rng = np.random.default_rng([seed, 0x7A11])
    lo, hi = np.log(TRAINING_GAP_RANGE)
    traffic = TrafficSpec(
        mean_gap=float(np.exp(rng.uniform(lo, hi))),
        gap_std=1.5,
        headway=1.5,
        headway_spread=1.0 / 3.0,
        eta_c_min=0.0,
        eta_c_max=1.0,
        closed_lane_vehicles=True,
        closed_lane_gap=float(rng.uniform(10.0, 40.0)),
        lane_changes=True,
    )
    ego_start = float(rng.uniform(90.0, 190.0))
    return ScenarioSpec(
        name="training",
        road=RoadSpec(),
        traffic=traffic,
        ego_start=ego_start,
        seed=seed,
    )


def get_scenario(name: str, seed: int = 0) -> ScenarioSpec:
    """Preset ``name`` (or the training scene for ``seed``); unknown names raise ``KeyError``."""
    if name == "training":
        return training_scene(seed)
    if name not in PRESETS:
        raise KeyError(f"unknown scenario {name!r}; choose one of {', '.join(scenario_names())}")
    return dataclasses.replace(PRESETS[name], seed=seed)


def scenario_names() -> list[str]:
    return [*PRESETS, "training"]
