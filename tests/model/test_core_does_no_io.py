"""The pure core (mavobs.model, .observers, .controllers, .trajectories) reads no file: configs
and vehicles are loaded at the edge (mavobs.config) and passed in.

Each check runs in a fresh interpreter with ``builtins.open``/``io.open``,
``tomllib.load``/``loads`` and ``pathlib.Path.open``/``read_text``/``read_bytes`` patched to
record the call and raise (a BaseException, so no ``except Exception`` in the code under test
can hide it). Third-party modules the core imports are imported before the patches, and
numba's own reads (its kernel cache, ``cache=True``, and its plugins' entry points when it
first compiles) pass: they are numba's I/O, not the core's. Kernels under ``mavobs._jit`` run
interpreted; the few always compiled (the ekf's, the ukf's, the allocator's) load from numba's
cache, or compile on a clean checkout (hence the long timeout).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import mavobs

CORE_PACKAGES = ("model", "observers", "controllers", "trajectories")


def core_modules() -> list[str]:
    root = Path(mavobs.__file__).parent
    mods = []
    for pkg in CORE_PACKAGES:
        mods.append(f"mavobs.{pkg}")
        mods += [f"mavobs.{pkg}.{p.stem}" for p in sorted((root / pkg).glob("*.py"))
                 if p.stem != "__init__"]
    return mods


def third_party_imports() -> list[str]:
    """Every non-mavobs module the core's sources import (anywhere in a file): imported before
    the patches, since their own start-up reads (numba's CPU probe, zip imports) are not the
    core's."""
    root = Path(mavobs.__file__).parent
    names = set()
    for pkg in CORE_PACKAGES:
        for p in (root / pkg).glob("*.py"):
            for node in ast.walk(ast.parse(p.read_text())):
                if isinstance(node, ast.Import):
                    names.update(a.name for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names.add(node.module)
    return sorted(n for n in names if n.split(".")[0] != "mavobs")


_PATCH = r'''
import builtins, importlib, io, json, os, pathlib, sys, tomllib, traceback
for _m in THIRD_PARTY:
    importlib.import_module(_m)

READS = []

class FileRead(BaseException):
    pass

import numba
NUMBA_DIR = os.path.dirname(numba.__file__) + os.sep

def _numba_io(frame):
    # numba reading its kernel cache (cache=True) or its plugins' entry points when it first
    # compiles is numba's I/O, not the core's
    while frame is not None:
        if frame.f_code.co_filename.startswith(NUMBA_DIR):
            return True
        frame = frame.f_back
    return False

def _refuse(what, orig):
    def f(*args, **kwargs):
        if _numba_io(sys._getframe(1)):
            return orig(*args, **kwargs)
        where = "".join(traceback.format_stack(limit=40)[:-1])
        READS.append(f"{what}{args[:1]!r}\n{where}")
        raise FileRead(f"{what} {args[:1]!r}")
    return f

def patch():
    builtins.open = io.open = _refuse("open", builtins.open)
    tomllib.load = _refuse("tomllib.load", tomllib.load)
    tomllib.loads = _refuse("tomllib.loads", tomllib.loads)
    for name in ("open", "read_text", "read_bytes"):
        setattr(pathlib.Path, name, _refuse(f"Path.{name}", getattr(pathlib.Path, name)))

def report(**extra):
    sys.stdout.write(json.dumps({"reads": READS, **extra}) + "\n")
'''

# Import every core module with the patches in place; the loader (mavobs.config) must not come
# with them.
_IMPORT = _PATCH + r'''
import importlib
patch()
errors = []
for m in MODULES:
    try:
        importlib.import_module(m)
    except BaseException as exc:
        errors.append(f"{m}: {type(exc).__name__}: {exc}")
report(errors=errors, loader=[m for m in ("mavobs.config",) if m in sys.modules])
'''

# Load every config at the edge first; then, patched, build each observer and controller from
# them (and each observer with config=None: dataclass defaults or a one-line refusal), step it
# once, and sample each trajectory.
_BUILD = _PATCH + r'''
import numpy as np
from mavobs import _jit
_jit.set_mode(_jit.INTERPRETED)
from mavobs.controllers import CONTROLLERS, PAPER_VEHICLE, load_controller_config, make_controller
from mavobs.model.params import load_vehicle
from mavobs.observers import OBSERVERS, make_observer
from mavobs.trajectories import load_mission

VEH = load_vehicle("ekbf_smc")
VEHICLES = {n: load_vehicle(n) for n in set(PAPER_VEHICLE.values()) | {"ekbf_smc"}}
OBS_CFG = {n: make_observer(n, VEH).config for n in OBSERVERS}
CTRL_CFG = {n: load_controller_config(n) for n in CONTROLLERS}
MISSION = load_mission("square")

patch()
from mavobs.config import ConfigError
from mavobs.model import dynamics, mixing, state as S
from mavobs.controllers.base import Reference
from mavobs.trajectories import Helix, Hold, PointToPoint, Waypoints, make_trajectory

done, errors = [], []

def run(what, fn):
    try:
        fn()
        done.append(what)
    except FileRead as exc:
        errors.append(f"{what}: read a file: {exc}")
    except ConfigError as exc:
        if "\n" in str(exc):
            errors.append(f"{what}: refusal on more than one line: {exc}")
        else:
            done.append(f"{what} (refused: {exc})")
    except BaseException as exc:
        errors.append(f"{what}: {type(exc).__name__}: {exc}")

u = dynamics.hover_input(VEH)
y = S.hover_state((0.0, 0.0, 1.0))

def step_observer(obs):
    obs.reset(y)
    est = obs.step(y, u, 0.01)
    assert np.all(np.isfinite(est.x))

for name in OBSERVERS:
    cls = type(make_observer(name, VEH, config=OBS_CFG[name]))
    run(f"observer {name} from its config", lambda: step_observer(cls(config=OBS_CFG[name], vehicle=VEH)))
    run(f"observer {name} config=None", lambda: step_observer(cls(vehicle=VEH)))
    run(f"make_observer {name}", lambda: step_observer(make_observer(name, VEH, config=OBS_CFG[name])))

for name in CONTROLLERS:
    veh = VEHICLES[PAPER_VEHICLE[name]]
    def step_controller():
        ctrl = make_controller(name, veh, CTRL_CFG[name])
        ctrl.reset()
        ref = Hold((0.0, 0.0, 1.0)).sample(0.0)
        ctrl.update(0.0, S.hover_state((0.1, 0.0, 0.9)), ref, 0.01)
    run(f"controller {name}", step_controller)

for what, traj in (("hold", lambda: make_trajectory("hold")),
                   ("p2p", lambda: make_trajectory("p2p:1,0,2")),
                   ("helix", lambda: make_trajectory("helix")),
                   ("Helix", lambda: Helix()),
                   ("PointToPoint", lambda: PointToPoint((0, 0, 1), (1, 0, 1), 2.0)),
                   ("Waypoints", lambda: Waypoints(MISSION))):
    run(f"trajectory {what}", lambda: traj().sample(0.5))

run("model", lambda: (dynamics.f(0.0, y, u, VEH), dynamics.jacobian_x(0.0, y, u, VEH),
                      mixing.mixer_matrix(VEH)))
report(done=done, errors=errors)
'''


def _run(script: str) -> dict:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    script = f"THIRD_PARTY = {third_party_imports()!r}\n" + script
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_importing_the_core_reads_nothing_and_brings_no_loader():
    out = _run(f"MODULES = {core_modules()!r}\n" + _IMPORT)
    assert not out["reads"], "\n".join(out["reads"])
    assert not out["errors"], "\n".join(out["errors"])
    assert not out["loader"], f"importing the core imported {out['loader']}"


def test_building_and_stepping_the_core_reads_nothing():
    out = _run(_BUILD)
    assert not out["reads"], "\n".join(out["reads"])
    assert not out["errors"], "\n".join(out["errors"])
    assert len(out["done"]) >= 3 * 8 + 3 + 6 + 1, out["done"]


def _differing_fields(a, b) -> list[str]:
    import dataclasses

    import numpy as np

    out = []
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if f.name == "source":
            continue
        if isinstance(va, str) or isinstance(vb, str):
            same = va == vb
        else:
            xa, xb = np.broadcast_arrays(np.asarray(va, dtype=float), np.asarray(vb, dtype=float))
            same = bool(np.array_equal(xa, xb))
        if not same:
            out.append(f.name)
    return out


def test_config_none_is_the_dataclass_defaults_which_match_the_shipped_configs():
    """An observer class given config=None takes its dataclass defaults (no file); make_observer
    given None takes the shipped configs/observers/<name>.toml. They give the same numbers for
    every observer but smo: smo.toml's lambda2 is 40 on the positions, the default 20."""
    from mavobs.model.params import load_vehicle
    from mavobs.observers import OBSERVERS, make_observer, observer_class

    veh = load_vehicle("ekbf_smc")
    differ = {name: _differing_fields(observer_class(name)(vehicle=veh).config,
                                      make_observer(name, veh).config) for name in OBSERVERS}
    assert {k: v for k, v in differ.items() if v} == {"smo": ["lambda2"]}
