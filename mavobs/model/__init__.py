"""The pure model core: state layout, parameters, dynamics, Jacobians, mixing, integrators,
disturbances. numpy/scipy (and numba for compiled kernels) only: no I/O, no clock."""

from mavobs.model import state
from mavobs.model.dynamics import f, hover_input, jacobian_u, jacobian_x
from mavobs.model.params import DEFAULT_VEHICLE, VehicleParams, load_vehicle

__all__ = [
    "state", "f", "jacobian_x", "jacobian_u", "hover_input",
    "VehicleParams", "load_vehicle", "DEFAULT_VEHICLE",
]
