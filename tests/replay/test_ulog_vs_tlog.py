"""The same real PX4 1.16 SITL flight as the autopilot's ULog and as the ground station's tlog
(tests/data/README.md) gives the same measurements and estimates where the two share a
time_boot_ms: both go through one measurement path, so what differs is only what each log
holds (the ULog's positions at 125 Hz against the tlog's 50 Hz, the logger's subsampled body
rates). Measured on this pair (airborne samples, max): attitude 3e-8 rad, position 1.7 cm,
velocity reference 0.06 m/s, Euler-rate reference 0.16 rad/s (median 0.018), hgo's velocity
estimate 0.04 m/s (95th percentile 0.03) but for the second after PX4's in-flight reset,
which only the ULog shows (its reset counters) and where hgo restarts (up to 1 m/s there)."""

import csv
from pathlib import Path

import numpy as np
import pytest

from mavobs.model.params import load_vehicle
from mavobs.replay import output
from mavobs.replay.session import replay_file

DATA = Path(__file__).resolve().parents[1] / "data"
VEHICLE = load_vehicle("ekbf_smc")


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    d = tmp_path_factory.mktemp("ulog_vs_tlog")
    rows = {}
    for kind in ("ulg", "tlog"):
        res = replay_file(DATA / f"px4-1.16-sih-offboard.{kind}", ["hgo"], VEHICLE, progress=False)
        out = d / f"{kind}.csv"
        output.write_csv(str(out), [(kind, res.replay)])
        with open(out, newline="") as f:
            rows[kind] = list(csv.DictReader(f))
    by_ms = {int(r["time_boot_ms"]): r for r in rows["tlog"]}
    both = [(r, by_ms[int(r["time_boot_ms"])]) for r in rows["ulg"] if int(r["time_boot_ms"]) in by_ms]
    air = [(u, t) for u, t in both if u["phase"] == t["phase"] == "airborne"]
    return rows, both, air


def _diff(pairs, col):
    return np.array([abs(float(u[col]) - float(t[col])) for u, t in pairs if u[col] and t[col]])


def test_the_two_logs_share_most_of_the_tlogs_samples(pairs):
    rows, both, air = pairs
    assert len(rows["ulg"]) > len(rows["tlog"])          # PX4 logs faster than it streams
    assert len(both) > 0.4 * len(rows["tlog"]) and len(air) > 800


def test_measurements_agree(pairs):
    _, both, air = pairs
    for col in ("meas_phi_rad", "meas_theta_rad", "meas_psi_rad"):
        assert _diff(both, col).max() < 1e-6              # the same vehicle_attitude, float32
    for col in ("meas_x_m", "meas_y_m", "meas_z_m"):
        assert _diff(air, col).max() < 0.05               # a position within 5 ms of the other's
    for col in ("ref_vx_m_s", "ref_vy_m_s", "ref_vz_m_s"):
        assert _diff(air, col).max() < 0.15
    for col in ("ref_dphi_rad_s", "ref_dtheta_rad_s", "ref_dpsi_rad_s"):
        d = _diff(air, col)
        assert np.median(d) < 0.04 and d.max() < 0.4     # rates the logger did not keep


def test_estimates_agree_but_where_only_the_ulog_sees_px4s_reset(pairs):
    rows, _, air = pairs
    # the ULog holds PX4's reset counters: hgo restarts at the in-flight heading/xy reset at
    # time_boot_ms 16608, which the tlog cannot see; for a second after it the two differ by
    # up to 1 m/s (vz), elsewhere by centimetres per second
    resets = [int(r["time_boot_ms"]) for r in rows["ulg"] if r["est_reset"] == "1"]
    assert any(16_000 <= t <= 17_500 for t in resets)
    after = [(u, t) for u, t in air
             if any(0 <= int(u["time_boot_ms"]) - r <= 1000 for r in resets)]
    calm = [(u, t) for u, t in air if (u, t) not in after]
    assert _diff(after, "hgo_vz_m_s").max() > 0.3
    for col in ("hgo_vx_m_s", "hgo_vy_m_s", "hgo_vz_m_s"):
        d = _diff(calm, col)
        assert np.quantile(d, 0.95) < 0.1 and d.max() < 0.3
    for col in ("hgo_phi_rad", "hgo_theta_rad", "hgo_psi_rad"):
        assert np.quantile(_diff(calm, col), 0.95) < 0.01
