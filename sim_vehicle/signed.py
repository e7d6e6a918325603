"""``--signing-key``: sim_vehicle as a signed autopilot, through pymavlink's MAVLink 2 signing
(``mavobs.mavlink.signing``). One signing state is shared by every link and every UDP peer's
parser, as ArduPilot keeps one set of stream timestamps for all channels: a packet captured on
one port and replayed from another is as old as it was. Everything sent is signed; received
packets must carry a valid signature with a timestamp newer than their stream's, except
HEARTBEAT and RADIO_STATUS, which are accepted unsigned (ArduPilot, PX4)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink import signing

NAME = {v: k[len("MAVLINK_MSG_ID_"):] for k, v in vars(mavlink).items() if k.startswith("MAVLINK_MSG_ID_")}

#: stats key for each failure (see signing.harden)
FAILURE_KEYS = {"replay": "sig_replayed", "stale": "sig_stale", "signature": "sig_bad",
                "unsigned": "unsigned_rejected"}


class SignedLinks:
    def __init__(self, key_path: str, sysid: int):
        self.key_path = key_path
        self.key = signing.load_key(key_path)
        self.store = signing.TimestampStore(key_path)
        self.master = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        signing.setup(self.master, self.key, self.store)
        self.store.save(self.master.signing.timestamp)

    def signer(self, mav) -> None:
        """Applied to every MAVLink object a link creates."""
        signing.share(mav, self.master)

    @property
    def state(self):
        return self.master.signing

    def classify(self, reason: str, data) -> tuple[str, str] | None:
        """A BAD_DATA's reason and bytes -> (stats key, log text) if it was refused for its
        signature, else None."""
        why = signing.rejection_kind(reason)
        if why is None:
            return None
        b = bytes(data)
        if len(b) >= 10 and b[0] == 0xFD:
            msgid = b[7] | b[8] << 8 | b[9] << 16
        elif len(b) >= 6:
            msgid = b[5]
        else:
            msgid = -1
        name = NAME.get(msgid, f"message {msgid}")
        text = {"replay": "replayed (old timestamp)", "stale": "stale (new stream over a minute old)",
                "signature": "badly signed", "unsigned": "unsigned"}[why]
        return FAILURE_KEYS[why], f"{text} {name}"

    def refresh(self) -> None:
        signing.refresh(self.master, self.store)

    def counts(self) -> dict:
        sg = self.state
        return {"signed_ok": sg.goodsig_count, "unsigned_accepted": sg.unsigned_count}
