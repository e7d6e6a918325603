"""Measure each link fault as a pymavlink client sees it (the README table):

    python tests/sim_vehicle_security/measure_faults.py

For each fault: sim-vehicle --speedup 4 --duration 40 (real time x4, so the faults run on
wall time: 10 s per case; no setpoints; every stream at 20 Hz simulated) sends to a pymavlink
client on UDP loopback, which counts what arrives: messages, BAD_DATA (failed CRC), ATTITUDE
frames out of order and repeated (same time_boot_ms), and the longest gap in time_boot_ms.
The sim's own counters are printed beside them."""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent / "sim_vehicle"))

from sv_helpers import SimProc, connect, free_udp_port  # noqa: E402
from sv_security import fault_counts  # noqa: E402

CASES = [
    ("none", []),
    ("loss 20 %", ["--loss", "0.2"]),
    ("delay 100 ms", ["--delay", "100"]),
    ("jitter 50 ms", ["--jitter", "50"]),
    ("duplicate 10 %", ["--duplicate", "0.1"]),
    ("reorder 10 %", ["--reorder", "0.1"]),
    ("corrupt 5 %", ["--corrupt", "0.05"]),
    ("blackout 5 s (wall) from 4 s", ["--blackout", "4:5"]),
]


def measure(extra):
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    conn.mav.robust_parsing = True
    sim = SimProc(["--speedup", "4", "--duration", "40", "--no-noise", "--stream-rate", "20", "--seed", "1",
                   "--out", f"127.0.0.1:{port}", *extra])
    n = bad = ooo = rep = 0
    last_tb = None
    gap = 0
    t_end = time.monotonic() + 60
    try:
        while time.monotonic() < t_end:
            m = conn.recv_match(blocking=True, timeout=1.0)
            if m is None:
                if sim.proc.poll() is not None:
                    break
                continue
            if m.get_type() == "BAD_DATA":
                bad += 1
                continue
            n += 1
            if m.get_type() == "ATTITUDE":
                tb = m.time_boot_ms
                if last_tb is not None:
                    if tb < last_tb:
                        ooo += 1
                    elif tb == last_tb:
                        rep += 1
                    else:
                        gap = max(gap, tb - last_tb)
                last_tb = tb if last_tb is None else max(tb, last_tb)
    finally:
        out, _ = sim.stop()
        conn.close()
    f = fault_counts(out) if "faults out" in out else {}
    return n, bad, ooo, rep, gap, f


def main():
    print("| fault | sim sent | client got | BAD_DATA | ATTITUDE out of order | repeated "
          "| longest gap ms | sim counters |")
    print("|---|---|---|---|---|---|---|---|")
    for name, extra in CASES:
        n, bad, ooo, rep, gap, f = measure(extra)
        sent = f.get("sent", "")
        cnt = " ".join(f"{k}={v}" for k, v in f.items() if v and k not in ("sent", "delivered"))
        print(f"| {name} | {sent} | {n} | {bad} | {ooo} | {rep} | {gap} | {cnt} |", flush=True)


if __name__ == "__main__":
    main()
