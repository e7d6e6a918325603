"""``mavobs tune smc`` end to end through mavobs.cli.main: a tiny seeded GA writes a gains file
that make_controller loads back; the cost ranks good gains below bad ones; bad arguments are
one-line errors."""

import numpy as np
import pytest

from mavobs import cli
from mavobs.controllers import load_controller_config, make_controller
from mavobs.model.params import load_vehicle
from mavobs.tune import Scenario, population_cost


def test_tiny_seeded_ga_writes_loadable_gains(tmp_path, capsys):
    out = tmp_path / "gains.toml"
    args = ["tune", "smc", "--generations", "3", "--population", "4", "--seed", "7",
            "--out", str(out), "--duration", "2", "--dt", "0.01", "--no-progress"]
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    assert "J best" in text and str(out) in text
    cfg = load_controller_config("smc", out)
    ctrl = make_controller("smc", "ekbf_smc", out)
    assert ctrl.config == cfg and cfg.controller == "smc"
    # the file's J is the cost of its gains (recomputed), and never worse than Table 2's
    sc = Scenario(duration_s=2.0, dt_s=0.01)
    base = load_controller_config("smc")
    J = population_cost(np.vstack([cfg.params, base.params]), base, load_vehicle("ekbf_smc"), sc)
    assert J[0] <= J[1] + 1e-9
    import re

    j_file = float(re.search(r"J = ([0-9.eE+-]+)", out.read_text()).group(1))
    assert j_file == pytest.approx(J[0], rel=1e-4)   # gains are written to 6 digits
    # same seed, same result
    out2 = tmp_path / "again.toml"
    args2 = [a if a != str(out) else str(out2) for a in args]
    assert cli.main(args2) == 0
    assert load_controller_config("smc", out2).params.tolist() == cfg.params.tolist()


def test_cost_ranks_table2_far_below_unstable_gains():
    base = load_controller_config("smc")
    sc = Scenario(duration_s=3.0, dt_s=0.005)
    bad = base.params.copy()
    bad[:3] = 0.2            # sluggish attitude surfaces
    bad[6:9] = 0.1
    J = population_cost(np.vstack([base.params, bad]), base, load_vehicle("ekbf_smc"), sc)
    assert np.all(np.isfinite(J)) and J[0] < J[1]


@pytest.mark.parametrize("argv, msg", [
    (["tune", "pid"], "choose one of smc"),
    (["tune", "smc", "--population", "1"], "--population >= 2"),
    (["tune", "smc", "--vehicle", "nosuch"], "unknown vehicle"),
    (["tune", "smc", "--base", "backstepping"], "for controller 'backstepping'"),
    (["tune", "smc", "--dt", "-1"], "dt_s"),
    (["tune", "smc", "--out", "/no/such/dir/g.toml"], "writable"),
])
def test_bad_arguments_are_one_line_errors(argv, msg, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err and err.count("\n") == 1
