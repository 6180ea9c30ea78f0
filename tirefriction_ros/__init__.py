"""Slip-slope estimation of the maximum tire-road friction coefficient.

Implements Mueller, Uchanski and Hedrick, "Estimation of the Maximum Tire-Road
Friction Coefficient", ASME J. Dyn. Sys. Meas. Control 125 (2003) 607-617.
"""

from __future__ import annotations

__version__ = '0.1.0'
