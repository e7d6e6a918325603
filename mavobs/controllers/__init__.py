"""Controllers of the papers, one contract (see :mod:`mavobs.controllers.base`)::

    ctrl = make_controller("smc", "ekbf_smc")            # gains: configs/controllers/smc.toml
    ctrl = make_controller("smc", vehicle, "gains.toml")  # a gains file (e.g. from mavobs tune)
    ctrl.reset(); cmd = ctrl.update(t, x_hat, ref, dt)

Names: ``backstepping`` (paper 1), ``smc`` (paper 2), ``iecon2006`` (paper 3).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mavobs import config as _config
from mavobs.config import ConfigError
from mavobs.controllers.backstepping import Backstepping, BacksteppingConfig
from mavobs.controllers.base import Command, Reference
from mavobs.controllers.common import ControllerInputError, Limits
from mavobs.controllers.iecon2006 import Iecon2006, Iecon2006Config
from mavobs.controllers.smc import Smc, SmcConfig
from mavobs.model.params import VehicleParams, load_vehicle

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
    configs/controllers/), or the shipped ``configs/controllers/<name>.toml``."""
    _, cfg_cls = _check_name(name)
    if gains is None:
        gains = name
    if dataclasses.is_dataclass(gains) and not isinstance(gains, type):
        if not isinstance(gains, cfg_cls):
            raise ConfigError(f"controller '{name}' needs a {cfg_cls.__name__}, got "
                              f"{type(gains).__name__}")
        return gains
    path = _config.resolve("controllers", gains)
    data = _config.read_toml(path)
    other = data.get("controller", name)
    if other != name:
        raise ConfigError(f"{path}: gains file is for controller '{other}', not '{name}'")
    return _config.build(cfg_cls, data, where=str(path))


def flight_gains(name: str) -> str | None:
    """The shipped gains a flight (``mavobs run`` / ``mavobs demo``) uses for controller
    ``name`` when none is given: ``configs/controllers/<name>_flight.toml`` where one exists
    (smc: Table 2's z row cannot reject a vertical force, see that file), else None (the
    paper's ``<name>.toml``)."""
    _check_name(name)
    return f"{name}_flight" if (_config.CONFIG_DIR / "controllers" / f"{name}_flight.toml").is_file() else None


def make_controller(name: str, vehicle: VehicleParams | str | Path, config=None):
    """A ready controller: ``name`` one of :data:`CONTROLLERS`, ``vehicle`` a VehicleParams or
    a vehicle name/path, ``config`` None (shipped gains), a config instance, or a gains file."""
    cls, _ = _check_name(name)
    veh = vehicle if isinstance(vehicle, VehicleParams) else load_vehicle(vehicle)
    return cls(load_controller_config(name, config), veh)


__all__ = [
    "CONTROLLERS", "PAPER_VEHICLE", "make_controller", "flight_gains", "load_controller_config", "Command",
    "Reference", "ControllerInputError", "Limits", "Backstepping", "BacksteppingConfig", "Smc",
    "SmcConfig", "Iecon2006", "Iecon2006Config",
]
