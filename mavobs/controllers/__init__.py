"""Controllers of the papers, one contract (see :mod:`mavobs.controllers.base`)::

    ctrl = make_controller("smc", "ekbf_smc")            # gains: configs/controllers/smc.toml
    ctrl = make_controller("smc", vehicle, "gains.toml")  # a gains file (e.g. from mavobs tune)
    ctrl.reset(); cmd = ctrl.update(t, x_hat, ref, dt)

Names: ``backstepping`` (paper 1), ``smc`` (paper 2), ``iecon2006`` (paper 3).

This registry is the package's edge: a gains name or file becomes a config there
(:func:`mavobs.config.load_controller_config`, imported when it is called); each controller
class takes its config dataclass and a VehicleParams and reads no file.
"""

from __future__ import annotations

from pathlib import Path

from mavobs.controllers.backstepping import Backstepping, BacksteppingConfig
from mavobs.controllers.base import Command, Reference
from mavobs.controllers.common import ControllerInputError, Limits
from mavobs.controllers.iecon2006 import Iecon2006, Iecon2006Config
from mavobs.controllers.smc import Smc, SmcConfig
from mavobs.model.params import VehicleParams
from mavobs.model.validate import ConfigError

#: name -> (class, config dataclass)
CONTROLLERS: dict[str, tuple[type, type]] = {
    "backstepping": (Backstepping, BacksteppingConfig),
    "smc": (Smc, SmcConfig),
    "iecon2006": (Iecon2006, Iecon2006Config),
}
#: the vehicle each controller's shipped gains were chosen for (its paper's)
PAPER_VEHICLE = {"backstepping": "ireaco2013", "smc": "ekbf_smc", "iecon2006": "iecon2006"}

def _check_name(name: str) -> tuple[type, type]:
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller '{name}': choose one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name]


def load_controller_config(name: str, gains=None):
    """The frozen config of controller ``name``: from ``gains`` (a TOML path or a name in
    configs/controllers/), or the shipped ``configs/controllers/<name>.toml``
    (:func:`mavobs.config.load_controller_config`)."""
    from mavobs import config as edge

    return edge.load_controller_config(name, gains)


def flight_gains(name: str) -> str | None:
    """The shipped gains a flight (``mavobs run`` / ``mavobs demo``) uses for controller
    ``name`` when none is given: ``configs/controllers/<name>_flight.toml`` where one exists
    (smc: Table 2's z row cannot reject a vertical force, see that file), else None (the
    paper's ``<name>.toml``)."""
    from mavobs.config import CONFIG_DIR

    _check_name(name)
    return f"{name}_flight" if (CONFIG_DIR / "controllers" / f"{name}_flight.toml").is_file() else None


def make_controller(name: str, vehicle: VehicleParams | str | Path, config=None):
    """A ready controller: ``name`` one of :data:`CONTROLLERS`, ``vehicle`` a VehicleParams or
    a vehicle name/path, ``config`` None (shipped gains), a config instance, or a gains file."""
    from mavobs import config as edge

    cls, _ = _check_name(name)
    veh = vehicle if isinstance(vehicle, VehicleParams) else edge.load_vehicle(vehicle)
    return cls(edge.load_controller_config(name, config), veh)


__all__ = [
    "CONTROLLERS", "PAPER_VEHICLE", "make_controller", "flight_gains", "load_controller_config", "Command",
    "Reference", "ControllerInputError", "Limits", "Backstepping", "BacksteppingConfig", "Smc",
    "SmcConfig", "Iecon2006", "Iecon2006Config",
]
