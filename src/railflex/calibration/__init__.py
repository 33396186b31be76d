"""Elastostatic calibration (stage 4): measurements of the tool's displacement under known
loads, the compliance parameters they identify, the identification itself, the planning of
the experiment and the calibrated compliance TOML."""

from railflex.calibration.measurements import Measurements, read_measurements
from railflex.calibration.observation import exact_displacement, observation_matrix
from railflex.calibration.parameters import Parameter, select_parameters

__all__ = [
    "Measurements",
    "Parameter",
    "exact_displacement",
    "observation_matrix",
    "read_measurements",
    "select_parameters",
]
