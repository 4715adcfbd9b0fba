"""Lane changes in dense traffic: an ego planner co-simulated with SUMO.

Public Python API (imported on first use, so that ``import cosim`` stays light):

- :func:`cosim.run` — one run of a scenario, returned as a :class:`cosim.RunResult`;
- :class:`cosim.RunResult` — ``summary``, ``outcome``, ``trajectories``, ``ego``, ``plans``;
- :func:`cosim.resolve_config` — the :class:`cosim.config.RunConfig` such a run uses.

The Gymnasium environment ``cosim/LaneChange-v0`` is registered by ``import cosim.env``
(:mod:`cosim.env`).  The command line is ``cosim`` (``cosim --help``).
"""

from __future__ import annotations

__all__ = ["RunResult", "resolve_config", "run"]


def __getattr__(name: str):
    if name in __all__:
        from cosim import api

        return getattr(api, name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
