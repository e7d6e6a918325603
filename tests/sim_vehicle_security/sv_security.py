"""Parsing what sim-vehicle prints at exit."""


def stats_of(out: str) -> dict:
    """The ``stats k=v ...`` line sim-vehicle prints at exit, as ints (t= dropped)."""
    line = out.split("stats ", 1)[1].splitlines()[0]
    return {k: int(v) for k, v in (kv.split("=") for kv in line.split()) if k != "t"}


def fault_counts(out: str, direction: str = "out") -> dict:
    line = next(ln for ln in out.splitlines() if f"faults {direction} " in ln)
    return {k: int(v) for k, v in (kv.split("=") for kv in line.split(": ", 2)[-1].split())}


def command_retry(conn, cmd, *params, tries=6, timeout=1.0):
    """COMMAND_LONG resent until a COMMAND_ACK arrives (what a GCS does on a lossy link);
    returns (result, attempts)."""
    from sv_helpers import wait_msg
    p = list(params) + [0.0] * (7 - len(params))
    for k in range(1, tries + 1):
        conn.mav.command_long_send(conn.target_system or 1, 1, cmd, k - 1, *p)
        try:
            return wait_msg(conn, "COMMAND_ACK", timeout, cond=lambda m: m.command == cmd).result, k
        except AssertionError:
            continue
    raise AssertionError(f"no COMMAND_ACK for {cmd} after {tries} tries")
