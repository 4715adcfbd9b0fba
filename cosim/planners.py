"""Planners by name, as ``cosim run --planner NAME`` knows them (``cosim.config.PLANNERS``)."""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from cosim.config import PLANNERS, RunConfig, nnmpc_params, predictor_model, vehicle_params
from nnmpc.interface import Planner, PlannerInput, PlannerOutput
from nnmpc.params import NNMPCParams
from nnmpc.prediction import ConstantVelocityPredictor, Predictor


class SumoPlanner(Planner):
    """SUMO's own car-following and lane-change models drive the ego (the SUMO user's baseline).

    The ego is an ordinary SUMO vehicle with its lane-change model on and ``v_ref`` as its
    maximum speed; the simulation only observes it.
    """

    name = "sumo"
    drives_ego = False

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        return PlannerOutput(np.zeros((0, 3)), 0.1, "sumo")


def make_predictor(config: RunConfig, params: NNMPCParams) -> Predictor:
    """The predictor ``config.planner.predictor`` at the planner's step ``params.dt`` (the
    Social-GAN: ``predictor_model``'s checkpoint, one call per two steps with
    ``params.paired_prediction``)."""
    name = config.planner.predictor
    if name == "cv":
        return ConstantVelocityPredictor(dt=params.dt)
    if name == "sgan":
        from nnmpc.sgan import SGANPredictor  # torch is imported only when asked for

        return SGANPredictor(
            predictor_model(config), dt=params.dt, device=config.planner.device,
            two_step=params.paired_prediction,
        )  # fmt: skip
    raise KeyError(f"unknown predictor {name!r}; choose cv or sgan")


def nnmpc_planner(config: RunConfig) -> Planner:
    """The NNMPC (``planner=nnmpc``) with ``config``'s predictor, parameters and vehicle."""
    from nnmpc.nnmpc import NNMPCPlanner

    params = nnmpc_params(config)
    return NNMPCPlanner(params, make_predictor(config, params), vehicle_params(config))


def game_tree_planner(config: RunConfig) -> Planner:
    """The game tree after Isele 2019, a method of its own (``nnmpc.literature.game_tree``)."""
    from nnmpc.literature.game_tree import GameTreePlanner

    return GameTreePlanner(vehicle=vehicle_params(config), v_ref=config.planner.v_ref)


def probabilistic_planner(config: RunConfig) -> Planner:
    """The yielding classifier after Wei et al. 2013 (``nnmpc.literature.probabilistic``)."""
    from nnmpc.literature.probabilistic import ProbabilisticPlanner

    return ProbabilisticPlanner(vehicle=vehicle_params(config), v_ref=config.planner.v_ref)


def game_tree_rule_planner(config: RunConfig) -> Planner:
    """The game tree's decision rule on the NNMPC's candidates and safety rules."""
    from nnmpc.baselines import GameTreeRulePlanner

    return GameTreeRulePlanner(nnmpc_params(config), vehicle=vehicle_params(config))


def probabilistic_rule_planner(config: RunConfig) -> Planner:
    """The probabilistic decision rule on the NNMPC's candidates and safety rules."""
    from nnmpc.baselines import ProbabilisticRulePlanner

    return ProbabilisticRulePlanner(nnmpc_params(config), vehicle=vehicle_params(config))


def keep_lane_planner(config: RunConfig) -> Planner:
    """Lane keeping at ``planner.v_ref``: never changes lane (a sanity baseline)."""
    from nnmpc.keep_lane import KeepLaneParams, KeepLanePlanner

    return KeepLanePlanner(KeepLaneParams(v_ref=config.planner.v_ref))


def sumo_planner(config: RunConfig) -> Planner:
    """SUMO's own driver models drive the ego (:class:`SumoPlanner`)."""
    return SumoPlanner()


def planner_factory(name: str) -> Callable[[RunConfig], Planner]:
    """The factory of planner ``name``: a registered name (``cosim.config.PLANNERS``), or
    ``module:attribute`` naming a callable ``RunConfig -> Planner`` of your own (importable
    where the runs happen).

    Unknown names raise ``KeyError`` listing the known ones.
    """
    module, sep, attr = PLANNERS.get(name, name).partition(":")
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
