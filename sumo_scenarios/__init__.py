"""SUMO inputs for lane-closure scenarios: specs, presets, and the generator that writes them."""

from sumo_scenarios.generator import (
    BROKEN_ID,
    EGO_ID,
    LaneChain,
    ScenarioError,
    ScenarioFiles,
    build,
    validate_xml,
)
from sumo_scenarios.presets import PRESETS, get_scenario, scenario_names, training_scene
from sumo_scenarios.spec import VEHICLE_LENGTH, VEHICLE_WIDTH, RoadSpec, ScenarioSpec, TrafficSpec

__all__ = [
    "BROKEN_ID",
    "EGO_ID",
    "PRESETS",
    "VEHICLE_LENGTH",
    "VEHICLE_WIDTH",
    "LaneChain",
    "RoadSpec",
    "ScenarioError",
    "ScenarioFiles",
    "ScenarioSpec",
    "TrafficSpec",
    "build",
    "get_scenario",
    "scenario_names",
    "training_scene",
    "validate_xml",
]
