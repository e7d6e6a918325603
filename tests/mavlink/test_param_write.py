"""param_write against a scripted autopilot over the in-memory link: a late PARAM_VALUE with the
old value (the answer to an earlier read) is not taken for a refusal; an autopilot that keeps
answering with its own value is refused; silence is 'no answer'."""

import pytest

from mavobs.mavlink import requests as rq
from mavobs.mavlink.link import memory_link


class Scripted:
    """Answers each PARAM_SET with the PARAM_VALUEs ``answers(n, value)`` returns (n: the set's
    number, from 0), queued before the companion reads them."""

    def __init__(self, conn, answers):
        self.conn, self.answers, self.n = conn, answers, 0

    def pump(self):
        while (m := self.conn.recv_msg()) is not None:
            if m.get_type() == "PARAM_SET":
                for v in self.answers(self.n, m.param_value):
                    self.conn.mav.param_value_send(m.param_id.encode(), v, 9, 1, 0)
                self.n += 1


def _link(answers):
    link, conn = memory_link()
    link.target_system, link.target_component = 1, 1
    ap = Scripted(conn, answers)
    orig = link.recv

    def recv(timeout_s=0.0):          # the autopilot answers whatever was sent so far
        ap.pump()
        return orig(timeout_s=0.0)
    link.recv = recv
    return link, ap


def test_a_late_echo_of_the_old_value_then_ours_is_taken():
    link, ap = _link(lambda n, v: [3.0, v])          # a stale read answer first, then the echo
    assert rq.param_write(link, "GUID_TIMEOUT", 1.0, timeout_s=0.2) == 1.0
    assert ap.n == 1


def test_only_the_old_value_on_two_tries_is_a_refusal():
    link, ap = _link(lambda n, v: [3.0])
    with pytest.raises(rq.RequestError, match="kept GUID_TIMEOUT=3, refused 1"):
        rq.param_write(link, "GUID_TIMEOUT", 1.0, timeout_s=0.1)
    assert ap.n == 2


def test_the_old_value_once_then_ours_on_the_next_try_is_taken():
    link, ap = _link(lambda n, v: [3.0] if n == 0 else [v])
    assert rq.param_write(link, "GUID_TIMEOUT", 1.0, timeout_s=0.1) == 1.0
    assert ap.n == 2


def test_silence_is_no_answer():
    link, ap = _link(lambda n, v: [])
    with pytest.raises(rq.RequestError, match="no answer setting parameter GUID_TIMEOUT"):
        rq.param_write(link, "GUID_TIMEOUT", 1.0, timeout_s=0.05, retries=2)
    assert ap.n == 3


def test_a_refusal_whose_answers_are_sometimes_lost_is_still_a_refusal():
    link, ap = _link(lambda n, v: [3.0] if n % 2 == 0 else [])
    with pytest.raises(rq.RequestError, match="kept GUID_TIMEOUT=3, refused 1"):
        rq.param_write(link, "GUID_TIMEOUT", 1.0, timeout_s=0.05, retries=3)
    assert ap.n == 4
