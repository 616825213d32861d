"""The two scales the options' coefficients are written in (plain Python, host side).

``h`` is Müller's support radius (every kernel is zero for r >= h); the classical
formulas of Monaghan (1992) and Morris et al. (1997) are written in the smoothing length
h' of kernels with support 2 h'.  ``k`` (m^2/s^2) is the stiffness of the linear EOS.
"""

from __future__ import annotations

import math


def sound_speed(k: float) -> float:
    """c = sqrt(k) (m/s) for the linear EOS p = k (rho - rho0)."""
    return math.sqrt(k)


def smoothing_length(h: float) -> float:
    """h' of Monaghan (1992) / Morris et al. (1997), whose kernels have support 2 h':
    Müller's support radius h maps to h' = h / 2."""
    return 0.5 * h
