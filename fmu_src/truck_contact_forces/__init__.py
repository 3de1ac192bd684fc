"""Truck tyre contact-force estimation by sliding-mode unknown-input observers (no FMI here).

The pure-Python core of the `ContactForceEstimator` FMU. It follows Khemoudj, Imine and
Djemai, IEEE CCA 2009, with the corrections of docs/method.md: `observers` (section 4),
`reconstruction` (sections 5 and 3.2), `springs` (the spring forces between their CAN
frames, section 5.6), `lateral_filter` (the lateral forces following their load, section 5.8),
`estimator` (all together, with the bad-input rules),
`settings` (observer type, gains, options and presets) and `interface` (the FMU variable
table). What it shares with the reference plant (signals, vehicle parameters, forward model)
is in the contract package `truck_contract`.
"""

from truck_contract import __version__

from .estimator import ContactForceEstimator
from .settings import ObserverSettings

__all__ = ["ContactForceEstimator", "ObserverSettings", "__version__"]
