import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from sv_helpers import SimProc, connect, free_udp_port, wait_msg  # noqa: E402


@pytest.fixture
def udp_sim():
    """Factory: start sim-vehicle in a subprocess sending to a free loopback port that a pymavlink
    client (udpin) listens on; every process is stopped at teardown."""
    started = []

    def start(*extra, lockstep=True):
        port = free_udp_port()
        conn = connect(f"udpin:127.0.0.1:{port}")
        args = ["--out", f"127.0.0.1:{port}", "--no-noise", "--stream-rate", "0",
                "--lockstep-timeout", "1.0", *extra]
        if lockstep:
            args.insert(0, "--lockstep")
        sim = SimProc(args)
        started.append((sim, conn))
        hb = wait_msg(conn, "HEARTBEAT", 60)
        conn.target_system = hb.get_srcSystem()
        conn.target_component = hb.get_srcComponent()
        return sim, conn

    yield start
    for sim, conn in started:
        try:
            sim.stop()
        finally:
            conn.close()
