"""Truck tyre contact-force estimation by sliding-mode unknown-input observers.

Pure numpy core of the `ContactForceEstimator` FMU (no FMI in this package). It follows
Khemoudj, Imine and Djemai, IEEE CCA 2009, as corrected in SPEC.md:
`observers` (SPEC 4), `reconstruction` (SPEC 5, 3.2), `vehicle_model` (SPEC 3),
`estimator` (both together), `signals` (the signal table of SPEC 6.1) and `parameters`
(vehicle parameter sets and observer settings).
"""

from .estimator import ContactForceEstimator
from .parameters import (ObserverSettings, ParameterError, VehicleParameters, available_parameter_sets,
                         load_vehicle_parameters)
from .signals import DERIVATIVE_NAMES, FORCE_NAMES, INPUT_NAMES, Status

__version__ = "0.1.0"

__all__ = ["ContactForceEstimator", "ObserverSettings", "ParameterError", "VehicleParameters",
           "available_parameter_sets", "load_vehicle_parameters", "DERIVATIVE_NAMES", "FORCE_NAMES",
           "INPUT_NAMES", "Status", "__version__"]
