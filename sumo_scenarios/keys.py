"""Dataclass fields that carry their unit and meaning: the help of every configuration key.

It lives in the lowest package so that the scenario specs, the planner's and the vehicle's
parameters (``nnmpc``) and the run configuration (``cosim.config``) all declare their keys the
same way; ``cosim scenarios`` prints what :func:`param` records.
"""

from __future__ import annotations

import dataclasses
from typing import Any

# The unit of a value without a physical one: a ratio, a count, a switch or a name.
NO_UNIT = "-"


def param(default: Any, unit: str, meaning: str) -> Any:
    """A dataclass field with ``default``, its ``unit`` (``"m"``, ``"m/s^2"``, ``NO_UNIT``...)
    and a one-line ``meaning``."""
    if not meaning or "\n" in meaning:
        raise ValueError(f"a key's meaning is one line of text, got {meaning!r}")
    return dataclasses.field(default=default, metadata={"unit": unit, "meaning": meaning})


def field_help(cls: type) -> dict[str, dict[str, str]]:
    """``{field: {"unit": ..., "meaning": ...}}`` of dataclass ``cls``, in field order; a field
    declared without :func:`param` has an empty unit and meaning."""
    return {
        f.name: {"unit": f.metadata.get("unit", ""), "meaning": f.metadata.get("meaning", "")}
        for f in dataclasses.fields(cls)
    }
