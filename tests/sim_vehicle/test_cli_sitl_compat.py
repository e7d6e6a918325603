"""sim-vehicle's command line as ArduPilot SITL / MAVProxy users type it: a listening port someone
already holds is refused in one line (exit 2); ``--out udp:`` sends as MAVProxy's ``--out`` does,
``udpbcast:`` broadcasts; ``--home -35.36,149.16,584[,HEADING]`` with a space works (the heading
is the initial yaw); and ``sim-vehicle ... | head -1`` runs to its end without a traceback."""

import csv
import math
import os
import re
import socket
import subprocess
import sys

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs import pipesafe
from sim_vehicle import cli
from sim_vehicle.links import UdpLink, make_udp_links
from sv_flight import takeoff
from sv_helpers import SimProc, connect, free_udp_port, set_interval, wait_msg

RUN = ["--lockstep", "--duration", "1", "--quiet"]


def _one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sim-vehicle: ") and "Traceback" not in err[0], err
    return err[0]


# --- 1. a listening port already in use -----------------------------------------------------

@pytest.mark.parametrize("reuse", [True, False], ids=["holder-reuseaddr", "holder-plain"])
@pytest.mark.parametrize("form", [["--listen", "udpin:127.0.0.1:{p}"], ["--listen", "udp:127.0.0.1:{p}"],
                                  ["--listen", "127.0.0.1:{p}"], ["--listen", "udpin:0.0.0.0:{p}"],
                                  ["--out", "udpin:127.0.0.1:{p}"]])
def test_listening_port_in_use_is_one_line_exit_2(form, reuse, capsys):
    """pymavlink's udpin (what MAVProxy and the companion use) binds with SO_REUSEADDR; a plain
    program does not: either way the port is taken and sim-vehicle must say so."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as holder:
        if reuse:
            holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        holder.bind(("127.0.0.1", 0))
        p = holder.getsockname()[1]
        argv = [form[0], form[1].format(p=p)] + (["--no-out"] if form[0] == "--listen" else [])
        assert cli.main(argv + RUN) == 2
    line = _one_error_line(capsys)
    assert f"UDP port {p} is already in use" in line, line


def test_second_sim_vehicle_on_the_same_listen_port_is_refused():
    """The QA scenario: two ``sim-vehicle --listen udpin:127.0.0.1:P`` both bound (SO_REUSEADDR)
    and each got part of the ground station's commands."""
    p = free_udp_port()
    first = SimProc(["--no-out", "--listen", f"udpin:127.0.0.1:{p}", "--speedup", "1"])
    try:
        first.read_line_with(f"local port {p}", timeout=60)
        second = subprocess.run([sys.executable, "-m", "sim_vehicle", "--no-out", "--listen",
                                 f"udpin:127.0.0.1:{p}", *RUN], capture_output=True, text=True, timeout=60)
        assert first.proc.poll() is None          # the first one is unaffected
    finally:
        first.stop()
    err = second.stderr.strip().splitlines()
    assert second.returncode == 2 and len(err) == 1, second
    assert err[0].startswith("sim-vehicle: ") and f"UDP port {p} is already in use" in err[0]


def test_a_port_sim_vehicle_holds_is_refused_to_others_too():
    """Without SO_REUSEADDR on sim-vehicle's socket, a later pymavlink udpin (SO_REUSEADDR, as
    MAVProxy binds) cannot share the port and take part of its traffic."""
    ln = UdpLink(1, listen=("127.0.0.1", 0))
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
            other.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            with pytest.raises(OSError):
                other.bind(("127.0.0.1", ln.local_port))
    finally:
        ln.close()


# --- 2. --out udp: sends, udpbcast: broadcasts ------------------------------------------------

@pytest.mark.parametrize("scheme", ["udp", "udpbcast", "udpout"])
def test_out_udp_and_udpbcast_send_like_mavproxy(scheme):
    """MAVProxy's ``--out udp:HOST:PORT`` is mavlink_connection(..., input=False): it sends to
    HOST:PORT. A ground station listening there gets HEARTBEATs and is answered."""
    p = free_udp_port()
    gcs = connect(f"udpin:127.0.0.1:{p}")
    sim = SimProc(["--out", f"{scheme}:127.0.0.1:{p}", "--speedup", "1"])
    try:
        line = sim.read_line_with(f"link {scheme}:127.0.0.1:{p}", timeout=60)
        local = int(re.search(r"local port (\d+)", line).group(1))
        assert local != p                                         # sends from its own port
        hb = wait_msg(gcs, "HEARTBEAT", 60, cond=lambda m: m.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
        assert hb.get_srcSystem() == 1
        gcs.mav.param_request_read_send(1, 1, b"SYSID_THISMAV", -1)
        pv = wait_msg(gcs, "PARAM_VALUE", 30, cond=lambda m: m.param_id == "SYSID_THISMAV")
        assert pv.param_value == 1
    finally:
        out, err = sim.stop()
        gcs.close()
    assert "Traceback" not in err


def test_udpbcast_sets_so_broadcast_and_answers_the_replier_only():
    """pymavlink's mavudp(broadcast=True): SO_BROADCAST on the socket; once someone replies the
    broadcast ends and the replier is answered (one copy, not one more via the broadcast)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        (ln,) = make_udp_links([f"udpbcast:127.0.0.1:{free_udp_port()}"], [], 1)
        try:
            assert ln.sock.getsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST) == 1
            assert ln._targets() == [ln.dest]
            hb = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
            buf = hb.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(hb)
            (msg, addr), = ln.feed(bytes(buf), peer.getsockname())
            assert msg.get_type() == "HEARTBEAT" and ln._targets() == [peer.getsockname()]
        finally:
            ln.close()
        (plain,) = make_udp_links([f"udp:127.0.0.1:{free_udp_port()}"], [], 1)
        try:
            assert plain.sock.getsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST) == 0
        finally:
            plain.close()


@pytest.mark.parametrize("url", ["foo:127.0.0.1:5760", "mcast:239.255.145.50:14550"])
def test_out_unknown_scheme_is_named(url, capsys):
    assert cli.main(["--out", url] + RUN) == 2
    line = _one_error_line(capsys)
    assert "udpbcast:HOST:PORT" in line and "unknown host" not in line, line


def test_help_lists_the_out_forms(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    for form in ("udpout:HOST:PORT", "udp:HOST:PORT", "udpbcast:HOST:PORT", "udpin:HOST:PORT"):
        assert form in out, form


# --- 3. --home with a space, and SITL's heading ----------------------------------------------

def _help_home_example(capsys) -> list[str]:
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    m = re.search(r"--home (-?[0-9.]+,[0-9.-]+,[0-9.]+,[0-9.]+)", out)
    assert m, out
    return ["--home", m.group(1)]


def _truth(tmp_path, argv):
    path = tmp_path / "truth.csv"
    assert cli.main(argv + ["--lockstep", "--duration", "0.5", "--no-out", "--quiet", "--truth", str(path),
                            "--truth-rate", "10"]) == 0
    return list(csv.DictReader(path.open()))


@pytest.mark.parametrize("home, yaw_nwu", [
    (["--home", "-35.363261,149.165230,584"], 0.0),
    (["--home", "-35.363261,149.165230,584,90"], -math.pi / 2),     # facing east: model yaw -90 deg
    (["--home", "-35.363261,149.165230,584,270"], math.pi / 2),
    (["--home=-35.363261,149.165230,584,45"], -math.pi / 4),
    (["--home", "35.363261,-149.165230,584"], 0.0),
    (["--gust", "-6,0,0,0.2", "--home", "-35.363261,149.165230,584"], 0.0),
])
def test_home_with_a_space_and_heading(home, yaw_nwu, tmp_path):
    rows = _truth(tmp_path, home)
    assert len(rows) == 6
    for r in rows:      # on the ground, disarmed: the heading stays
        assert float(r["psi"]) == pytest.approx(yaw_nwu, abs=1e-6)


def test_the_help_example_of_home_runs(tmp_path, capsys):
    example = _help_home_example(capsys)
    heading = float(example[1].split(",")[3])
    rows = _truth(tmp_path, example)
    assert math.degrees(-float(rows[-1]["psi"])) % 360 == pytest.approx(heading)


@pytest.mark.e2e
def test_heading_is_the_attitude_and_held_through_takeoff(udp_sim):
    """ArduPilot SITL ``--home LAT,LON,ALT,353``: the vehicle faces 353 deg; ATTITUDE and
    VFR_HUD say so, and a GUIDED takeoff keeps it."""
    sim, conn = udp_sim("--home", "-35.363261,149.165230,584,100", "--speedup", "5", lockstep=False)
    assert set_interval(conn, "ATTITUDE", 20) == mavlink.MAV_RESULT_ACCEPTED
    assert set_interval(conn, "VFR_HUD", 20) == mavlink.MAV_RESULT_ACCEPTED
    att = wait_msg(conn, "ATTITUDE", 30)
    assert math.degrees(att.yaw) == pytest.approx(100.0, abs=0.5)
    assert wait_msg(conn, "VFR_HUD", 30).heading == 100
    takeoff(conn)
    att = wait_msg(conn, "ATTITUDE", 30)
    assert math.degrees(att.yaw) == pytest.approx(100.0, abs=2.0)
    out, err = sim.stop()
    assert "Traceback" not in err


# --- 4. the reader of stdout goes away ------------------------------------------------------

def _sink():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    return s


def _check_complete(truth, tlog, n_rows):
    rows = list(csv.DictReader(truth.open()))
    assert len(rows) == n_rows and float(rows[-1]["t_s"]) == pytest.approx((n_rows - 1) / 50)
    log = mavutil.mavlink_connection(str(tlog))
    n = 0
    while (m := log.recv_match()) is not None:
        assert m.get_type() != "BAD_DATA"
        n += 1
    assert n > 100


def test_stdout_reader_gone_before_start(tmp_path):
    """Deterministic: the pipe's reader is closed before the first line, so every write fails."""
    truth, tlog = tmp_path / "t.csv", tmp_path / "t.tlog"
    r, w = os.pipe()
    os.close(r)
    with _sink() as sink:
        try:
            proc = subprocess.run([sys.executable, "-m", "sim_vehicle", "--lockstep", "--duration", "5",
                                   "--out", f"udpout:127.0.0.1:{sink.getsockname()[1]}", "--truth", str(truth),
                                   "--tlog", str(tlog)], stdout=w, stderr=subprocess.PIPE, text=True, timeout=120)
        finally:
            os.close(w)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
    _check_complete(truth, tlog, 251)


def test_piped_to_head_1(tmp_path):
    """The QA command line: ``sim-vehicle --lockstep --duration 5 | head -1``."""
    truth, tlog = tmp_path / "t.csv", tmp_path / "t.tlog"
    with _sink() as sink:
        cmd = (f"'{sys.executable}' -m sim_vehicle --lockstep --duration 5 --out "
               f"udpout:127.0.0.1:{sink.getsockname()[1]} --truth '{truth}' --tlog '{tlog}' 2>'{tmp_path}/err' "
               "| head -1; exit ${PIPESTATUS[0]}")
        proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=120)
    err = (tmp_path / "err").read_text()
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert proc.stdout.startswith("sim-vehicle: vehicle ") and len(proc.stdout.splitlines()) == 1
    _check_complete(truth, tlog, 251)


def test_pipesafe_drops_output_after_the_first_broken_pipe():
    r, w = os.pipe()
    f = os.fdopen(w, "w")
    s = pipesafe.PipeSafe(f)
    os.close(r)
    assert s.write("x\n") == 2
    s.flush()
    assert s.broken
    assert s.write("more\n") == 5            # dropped, no exception
    s.flush()
    f.close()
