"""`mavobs run --json` (issue 10 item 7): one JSON document on stdout at the end (units in the
key names, outcome and exit code, faults, events), everything else on stderr, so that
``mavobs run ... --json | python -m json.tool`` works; the summary table's unit column; --help
naming the choices; the monitor-mode note."""

import json

import pytest

from mavobs import cli
from mavobs.companion import summary
from mavobs.companion.simproc import SimProcess, free_udp_port


def _url():
    return f"udpin:127.0.0.1:{free_udp_port()}"


def test_no_autopilot_is_a_document_with_the_link_outcome(capsys):
    rc = cli.main(["run", "--connect", _url(), "--heartbeat-timeout", "0.3", "--json"])
    cap = capsys.readouterr()
    assert rc == 3
    doc = json.loads(cap.out)
    assert doc["command"] == "run" and doc["exit_code"] == 3 and doc["outcome"] == "link"
    assert "no autopilot HEARTBEAT" in doc["error"] and "no autopilot HEARTBEAT" in cap.err
    assert doc["mode"] == "monitor" and doc["events"] == [] and doc["faults"] == []


def test_a_mistake_is_a_document_too(capsys):
    rc = cli.main(["run", "--connect", _url(), "--observer", "nope", "--json"])
    cap = capsys.readouterr()
    assert rc == 2
    doc = json.loads(cap.out)
    assert doc["exit_code"] == 2 and doc["outcome"] == "user mistake" and "'nope'" in doc["error"]
    assert len(cap.err.strip().splitlines()) == 1


def test_help_names_the_observers_and_controllers(capsys):
    from mavobs.controllers import CONTROLLERS
    from mavobs.observers import OBSERVERS
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert ", ".join(OBSERVERS) in out and ", ".join(CONTROLLERS) in out


def test_the_monitor_mode_note_is_a_sentence(capsys):
    rc = cli.main(["run", "--connect", _url(), "--mission", "helix", "--controller", "smc",
                   "--heartbeat-timeout", "0.3"])
    out = capsys.readouterr().out
    assert rc == 3
    assert ("note: monitor mode (no --arm): the observer only watches, nothing is flown, so "
            "--mission and --controller have no effect") in out, out
    cli.main(["run", "--connect", _url(), "--gains", "g.toml", "--heartbeat-timeout", "0.3"])
    assert "so --gains has no effect" in capsys.readouterr().out


def test_the_table_puts_units_in_a_column_of_their_own():
    text = summary.table("t", [("tracking RMS", "m", "x 1"), ("", "m/s", "vx 2"),
                               ("faults", "", "none")])
    lines = text.splitlines()[2:]
    col = lines[0].index("x 1")
    assert lines[1].index("vx 2") == col                    # figures aligned after the unit
    assert lines[0].split()[2] == "m" and lines[1].split()[0] == "m/s"
    assert lines[2].split() == ["faults", "none"]


def test_clean_makes_strict_json():
    import numpy as np
    doc = summary.clean({"a": np.float64("nan"), "b": np.arange(3), "c": (1.5, float("inf")),
                         "d": np.bool_(True)})
    assert doc == {"a": None, "b": [0, 1, 2], "c": [1.5, None], "d": True}
    json.dumps(doc, allow_nan=False)


@pytest.mark.e2e
def test_a_monitor_against_the_emulator_is_one_document(tmp_path, capsys):
    sim = SimProcess(["--seed", "3", "--stream-rate", "20"], log_path=str(tmp_path / "sim.log"))
    with sim:
        rc = cli.main(["run", "--connect", sim.url, "--duration", "2", "--heartbeat-timeout", "120",
                       "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    doc = json.loads(cap.out)                                # nothing else on stdout
    assert doc["exit_code"] == 0 and doc["outcome"] == "done" and doc["mode"] == "monitor"
    assert doc["telemetry"]["attitude"] > 0 and doc["observer_steps"]["steps"] > 0
    rms = doc["est_autopilot_rms"]
    assert set(rms) == {"x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "phi_rad", "theta_rad",
                        "psi_rad", "dphi_rad_s", "dtheta_rad_s", "dpsi_rad_s"}
    assert rms["vx_m_s"] is not None and rms["vx_m_s"] >= 0
    assert any(e.startswith("autopilot 1/1") for e in doc["events"])
    # the human summary went to stderr, with its unit column
    assert "mavobs run summary" in cap.err and "mavobs run summary" not in cap.out
    rows = [ln.split() for ln in cap.err.splitlines()]
    assert ["m/s", "vx"] == next(r[:2] for r in rows if r[:1] == ["m/s"])
