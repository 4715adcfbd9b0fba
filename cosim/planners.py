"""Planners by name, as ``cosim run --planner NAME`` knows them."""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from cosim.config import RunConfig
from nnmpc.interface import Planner, PlannerInput, PlannerOutput
from nnmpc.keep_lane import KeepLaneParams, KeepLanePlanner
from nnmpc.nnmpc import NNMPCParams, NNMPCPlanner
from nnmpc.prediction import ConstantVelocityPredictor, Predictor
from nnmpc.profiles import enabled_extensions, switched_off


class SumoPlanner(Planner):
    """SUMO's own car-following and lane-change models drive the ego (the SUMO user's baseline).

    The ego is an ordinary SUMO vehicle with its lane-change model on and ``v_ref`` as its
    maximum speed; the simulation only observes it.
    """

    name = "sumo"
    drives_ego = False

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        return PlannerOutput(np.zeros((0, 3)), 0.1, "sumo")


def make_predictor(config: RunConfig, dt: float) -> Predictor:
    """The predictor ``config.planner.predictor`` at prediction step ``dt``."""
    name = config.planner.predictor
    if name == "cv":
        return ConstantVelocityPredictor(dt=dt)
    if name == "sgan":
        from nnmpc.sgan import SGANPredictor  # torch is imported only when asked for

        return SGANPredictor(config.planner.model, dt=dt, device=config.planner.device)
    raise KeyError(f"unknown predictor {name!r}; choose cv or sgan")


def nnmpc_params(config: RunConfig) -> NNMPCParams:
    """The NNMPC's parameters: its profile and extension switches (``nnmpc.profiles``)."""
    pc = config.planner
    enabled = enabled_extensions(pc.profile, pc.add, pc.drop)
    values = switched_off(enabled)
    if pc.eps0 > 0:
        values["eps_lng"] = pc.eps0
        if "lateral_buffer" not in enabled:
            values["eps_lat"] = pc.eps0
    if pc.max_vehicles > 0:
        values["max_agents"] = pc.max_vehicles
    return NNMPCParams(
        v_ref=pc.v_ref, soft_collision=pc.soft_collision,
        rollout_rate_limits=pc.rollout_rate_limits, **values,
    )  # fmt: skip


def _nnmpc(config: RunConfig) -> Planner:
    params = nnmpc_params(config)
    return NNMPCPlanner(params, make_predictor(config, params.dt))


def _game_tree(config: RunConfig) -> Planner:
    from nnmpc.baselines import GameTreePlanner

    return GameTreePlanner(nnmpc_params(config))


def _probabilistic(config: RunConfig) -> Planner:
    from nnmpc.baselines import ProbabilisticPlanner

    return ProbabilisticPlanner(nnmpc_params(config))


PLANNERS: dict[str, Callable[[RunConfig], Planner]] = {
    "nnmpc": _nnmpc,
    "game-tree": _game_tree,
    "probabilistic": _probabilistic,
    "keep-lane": lambda cfg: KeepLanePlanner(KeepLaneParams(v_ref=cfg.planner.v_ref)),
    "sumo": lambda cfg: SumoPlanner(),
}


def planner_factory(name: str) -> Callable[[RunConfig], Planner]:
    """The factory of planner ``name``: a registered name, or ``module:attribute`` naming a
    callable ``RunConfig -> Planner`` of your own (importable where the runs happen).

    Unknown names raise ``KeyError`` listing the known ones.
    """
    if name in PLANNERS:
        return PLANNERS[name]
    module, sep, attr = name.partition(":")
    if sep and module and attr:
        try:
            factory = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise KeyError(f"cannot load planner {name!r}: {exc}") from None
        if callable(factory):
            return factory
    raise KeyError(
        f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)} or give module:factory"
    )


def make_planner(config: RunConfig) -> Planner:
    """The planner ``config.planner.name`` (see :func:`planner_factory`); ``KeyError`` if a
    ``module:factory`` gives something that is not a :class:`nnmpc.interface.Planner`."""
    planner = planner_factory(config.planner.name)(config)
    if not isinstance(planner, Planner):
        raise KeyError(
            f"planner {config.planner.name!r} returned a {type(planner).__name__}, not a "
            "Planner (nnmpc.interface.Planner)"
        )
    return planner
