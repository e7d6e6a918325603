"""Paper 2's claims on the real scenario (configs/experiments/ekbf_smc.toml, 10 s, 1 kHz)."""

import math

import pytest

from mavobs.experiments import ekbf_smc


@pytest.fixture(scope="module")
def out():
    o = ekbf_smc.run(seed=0)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims if c.measured.startswith("blocked")))
    return o


def test_position_reaches_target(out):
    sc = ekbf_smc.load()
    assert out.numbers["final_pos_error_m"] < sc.pos_tol_m
    assert all(math.isfinite(t) for t in out.numbers["settle_pos_s"])


def test_attitude_settling(out):
    # The paper: roll, pitch, yaw stabilised in under 2 s. NOT reproduced. Yaw, which no other
    # loop disturbs: its surface starts at |s0| = (1 + alpha) pi/4 (psi = dpsi = pi/4) and the
    # switching term drives it to zero at K rad/s^2, so it cannot even reach the surface before
    # |s0| / K = 1.8 s with the shipped reading of Table 2 (yaw alpha 3.40, K 1.89), then decays
    # at alpha. Roll and pitch are pulled off zero by the position loop while it flies to
    # (2, 2, 2). We assert each angle settles within 2x the paper's bound, the yaw time is above
    # its reaching bound (less 20 % for the boundary layer), and the rows say NO past 2 s.
    from mavobs.controllers import load_controller_config

    sc = ekbf_smc.load()
    for a in ("roll", "pitch", "yaw"):
        ts = out.numbers[f"settle_{a}_s"]
        assert ts < 2 * sc.settle_limit_s, (a, ts)
        row = next(c for c in out.claims if c.claim.startswith(a))
        assert row.holds == (ts < sc.settle_limit_s)
    g = load_controller_config("smc")
    reach = (1 + g.alpha[2]) * sc.rotational_start / g.k[2]
    assert out.numbers["settle_yaw_s"] > 0.8 * reach


def test_ekbf_beats_the_noise(out):
    assert out.numbers["est_over_meas_rms_max"] < 0.5


def test_inner_loop_reading(out):
    # Read as attitude TRACKING (each angle's error to the attitude the SMC commands), roll and
    # pitch settle under the paper's 2 s with the EKBF in the loop; yaw is the same as above
    # (its command is the constant reference), so it stays above 2 s.
    sc = ekbf_smc.load()
    assert out.numbers["settle_cmd_roll_s"] < sc.settle_limit_s
    assert out.numbers["settle_cmd_pitch_s"] < sc.settle_limit_s
    assert out.numbers["settle_cmd_yaw_s"] == pytest.approx(out.numbers["settle_yaw_s"], abs=0.01)
