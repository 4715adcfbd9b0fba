"""The one place where SUMO's conventions meet the project's.

SUMO: a vehicle's position is the middle of its front bumper; its angle is navigational, degrees
clockwise from north (+y).  Project: the vehicle centre; heading in radians counter-clockwise
from +x.  With ``L`` the vehicle length and ``psi`` the heading,

    centre = front - (L / 2) (cos psi, sin psi),      psi = radians(90 - angle_nav).

Along a lane, SUMO's ``pos`` of a vehicle is its front bumper too: pos = s_centre + L / 2.
It has no dependencies beyond numpy; the scenario generator and the co-simulation both use it.
"""

from __future__ import annotations

import math

import numpy as np


def nav_deg_to_heading(angle_deg: float | np.ndarray) -> float | np.ndarray:
    """SUMO navigational angle [deg] -> heading [rad] in [-pi, pi)."""
    return (np.radians(90.0 - np.asarray(angle_deg)) + np.pi) % (2.0 * np.pi) - np.pi


def heading_to_nav_deg(psi: float) -> float:
    """Heading [rad] -> SUMO navigational angle [deg] in [0, 360)."""
    return (90.0 - math.degrees(psi)) % 360.0


def front_to_centre(x: np.ndarray, y: np.ndarray, psi: np.ndarray, length: np.ndarray):
    """Front-bumper position -> centre position (arrays broadcast)."""
    return x - 0.5 * length * np.cos(psi), y - 0.5 * length * np.sin(psi)


def centre_to_front(x: float, y: float, psi: float, length: float) -> tuple[float, float]:
    """Centre position -> front-bumper position."""
    return x + 0.5 * length * math.cos(psi), y + 0.5 * length * math.sin(psi)


def centre_to_front_lane_pos(s_centre: float, length: float) -> float:
    """Lane position of the front bumper (what SUMO's ``departPos`` means) from the centre's."""
    return s_centre + 0.5 * length
