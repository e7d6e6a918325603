import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent / "sim_vehicle"))

import pytest  # noqa: E402

from sv_helpers import SimProc, connect, free_udp_port, wait_msg  # noqa: E402


@pytest.fixture
def sim_client():
    """Factory: sim-vehicle as a subprocess sending to a free loopback port where a pymavlink
    client (udpin) listens; ``setup(conn)`` (e.g. signing) runs before the first packet is
    read. Every process and socket is closed at teardown."""
    started = []

    def start(*extra, lockstep=False, setup=None, hb_timeout=60):
        port = free_udp_port()
        conn = connect(f"udpin:127.0.0.1:{port}")
        if setup is not None:
            setup(conn)
        args = ["--out", f"127.0.0.1:{port}", "--no-noise", "--stream-rate", "0", *extra]
        if lockstep:
            args.insert(0, "--lockstep")
        sim = SimProc(args)
        started.append((sim, conn))
        hb = wait_msg(conn, "HEARTBEAT", hb_timeout)
        conn.target_system = hb.get_srcSystem()
        conn.target_component = hb.get_srcComponent()
        return sim, conn

    yield start
    for sim, conn in started:
        try:
            sim.stop()
        finally:
            conn.close()
