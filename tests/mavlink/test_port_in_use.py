"""A listening UDP port someone already holds is refused in one line (exit 2) before anything
is sent: pymavlink binds with SO_REUSEADDR, so without the check a second companion would share
the port and silently take part of the first one's telemetry."""

import socket

import pytest

from mavobs import cli
from mavobs.mavlink.link import LinkURLError, open_link


def _holder(reuse: bool) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    if reuse:                                 # as pymavlink's udpin does
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("127.0.0.1", 0))
    return s


@pytest.mark.parametrize("reuse", [True, False])
@pytest.mark.parametrize("form", ["udpin:127.0.0.1:{p}", "udp:127.0.0.1:{p}", "127.0.0.1:{p}",
                                  "udpin:0.0.0.0:{p}"])
def test_a_held_port_is_refused(form, reuse):
    h = _holder(reuse)
    try:
        url = form.format(p=h.getsockname()[1])
        with pytest.raises(LinkURLError, match="already in use"):
            open_link(url)
    finally:
        h.close()


def test_mavobs_run_on_a_held_port_is_one_line_exit_2(capsys):
    h = _holder(True)
    try:
        rc = cli.main(["run", "--connect", f"udpin:127.0.0.1:{h.getsockname()[1]}",
                       "--heartbeat-timeout", "1"])
    finally:
        h.close()
    err = capsys.readouterr().err
    assert rc == 2 and "already in use" in err and len(err.strip().splitlines()) == 1, err


def test_a_free_port_still_opens():
    h = _holder(False)
    port = h.getsockname()[1]
    h.close()
    link = open_link(f"udpin:127.0.0.1:{port}")
    link.close()
