"""The controller registry and contract: names, gains files, bad input, Command shape."""

import math

import numpy as np
import pytest

from mavobs.config import ConfigError
from mavobs.controllers import CONTROLLERS, PAPER_VEHICLE, ControllerInputError, make_controller
from mavobs.controllers.base import Command
from mavobs.trajectories import make_trajectory


def test_unknown_name_lists_the_accepted_ones():
    with pytest.raises(ConfigError) as exc:
        make_controller("pid", "ekbf_smc")
    for name in CONTROLLERS:
        assert name in str(exc.value)


def test_gains_file_of_another_controller_is_refused():
    with pytest.raises(ConfigError, match="for controller 'smc'"):
        make_controller("backstepping", "ireaco2013", "smc")


def test_bad_gains_files(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text('controller = "smc"\nalpha = [1, 2, 3]\n')
    with pytest.raises(ConfigError, match="expected 6 values"):
        make_controller("smc", "ekbf_smc", f)
    f.write_text('controller = "smc"\nalpha = [1, 2, 3, 4, 5, -6]\n')
    with pytest.raises(ConfigError, match="> 0"):
        make_controller("smc", "ekbf_smc", f)
    f.write_text('controller = "smc"\nswitching = "tanh"\n')
    with pytest.raises(ConfigError, match="sign or sat"):
        make_controller("smc", "ekbf_smc", f)
    with pytest.raises(ConfigError, match="no such file"):
        make_controller("smc", "ekbf_smc", tmp_path / "missing.toml")


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_contract(name):
    ctrl = make_controller(name, PAPER_VEHICLE[name])
    ctrl.reset()
    ref = make_trajectory("hold:0,0,1").sample(0.0)
    x = np.zeros(12)
    dt = getattr(ctrl, "ts_s", 0.01)
    cmd = ctrl.update(0.0, x, ref, dt)
    assert isinstance(cmd, Command)
    assert cmd.wrench.shape == (4,) and cmd.att_target_rad.shape == (3,)
    assert cmd.rate_ff_rad_s.shape == (3,)
    assert np.all(np.isfinite(cmd.wrench)) and cmd.thrust_n == pytest.approx(cmd.wrench[0])
    # climbing from rest: more than hover thrust
    assert cmd.thrust_n > ctrl.vehicle.hover_thrust_n
    bad = x.copy()
    bad[4] = math.nan
    with pytest.raises(ControllerInputError, match="vy"):
        ctrl.update(dt, bad, ref, dt)
    with pytest.raises(ControllerInputError):
        ctrl.update(dt, np.zeros(11), ref, dt)
    with pytest.raises(ControllerInputError):
        ctrl.update(dt, x, ref, 0.0)
    with pytest.raises(ControllerInputError):
        ctrl.update(dt, x, "hold", dt)
    # still usable after refusing bad input
    assert np.all(np.isfinite(ctrl.update(dt, x, ref, dt).wrench))
