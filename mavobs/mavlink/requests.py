"""Request/response exchanges with an autopilot over a :class:`~mavobs.mavlink.link.Link`:
telemetry rates (MAV_CMD_SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM as fallback), parameters
(read, write with verification, restore on exit), commands with COMMAND_ACK, modes (ArduCopter's
numbers, PX4's main and sub modes) and arming.

Waiting functions pass every other message they receive to ``on_other`` (so telemetry keeps
flowing into the measurement builder) and give up after a wall-clock timeout (link health).
"""

from __future__ import annotations

import struct
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.errors import UserError

#: ArduCopter custom_mode numbers
COPTER_MODES = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
                "LAND": 9, "BRAKE": 17, "GUIDED_NOGPS": 20}
COPTER_MODE_NAMES = {v: k for k, v in COPTER_MODES.items()}

#: the REQUEST_DATA_STREAM group ArduPilot puts each message in
STREAM_OF = {
    "ATTITUDE": mavlink2.MAV_DATA_STREAM_EXTRA1,
    "LOCAL_POSITION_NED": mavlink2.MAV_DATA_STREAM_POSITION,
    "GLOBAL_POSITION_INT": mavlink2.MAV_DATA_STREAM_POSITION,
    "SERVO_OUTPUT_RAW": mavlink2.MAV_DATA_STREAM_RC_CHANNELS,
    "ATTITUDE_TARGET": mavlink2.MAV_DATA_STREAM_EXTRA1,
    "SYS_STATUS": mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS,
    "GPS_RAW_INT": mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS,
}

RESULT_NAMES = {v.name.replace("MAV_RESULT_", ""): k for k, v in mavlink2.enums["MAV_RESULT"].items()}
RESULT_TEXT = {k: v.name.replace("MAV_RESULT_", "") for k, v in mavlink2.enums["MAV_RESULT"].items()}


class RequestError(UserError):
    """The autopilot refused or did not answer a request (one clear line)."""

    exit_code = 4


def wait_for(link, predicate, timeout_s: float, on_other=None):
    """Receive until ``predicate(msg)`` holds; return that message, or None after ``timeout_s``
    (wall clock). Other messages go to ``on_other``; our heartbeat keeps ticking."""
    deadline = time.monotonic() + timeout_s
    while True:
        link.tick()
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        msg = link.recv(timeout_s=min(0.05, left))
        if msg is None:
            continue
        if predicate(msg):
            return msg
        if on_other is not None:
            on_other(msg)


def _from_target(link, msg) -> bool:
    return link.target_system is None or msg.get_srcSystem() == link.target_system


def command_long(link, command: int, params=(0, 0, 0, 0, 0, 0, 0), timeout_s: float = 0.5,
                 on_other=None, retries: int = 5) -> int | None:
    """Send COMMAND_LONG and wait for its COMMAND_ACK; the MAV_RESULT or None (no answer).
    IN_PROGRESS acks are waited through. Six tries 0.5 s apart (MAVSDK's timeout): ArduPilot
    acknowledges at once, and on a lossy link a lost ACK costs half a second, not three."""
    p = list(params) + [0] * (7 - len(params))
    for attempt in range(retries + 1):
        link.mav.command_long_send(link.target_system or 0, link.target_component or 0, command,
                                   attempt, *[float(v) for v in p[:7]])
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            ack = wait_for(link, lambda m: m.get_type() == "COMMAND_ACK" and m.command == command
                           and _from_target(link, m), left, on_other)
            if ack is None:
                break
            if ack.result == mavlink2.MAV_RESULT_IN_PROGRESS:
                continue
            return int(ack.result)
    return None


def set_message_interval(link, msg_id: int, rate_hz: float, timeout_s: float = 0.5,
                         on_other=None, retries: int = 5) -> int | None:
    """MAV_CMD_SET_MESSAGE_INTERVAL for one message; the MAV_RESULT, or None when never
    answered. Resent while unanswered, every ``timeout_s`` (MAVSDK's 0.5 s): on a lossy link the
    ack is lost as often as the request, and repeating it is harmless. Six tries fail together
    with probability 0.36**6 = 0.2 % at 20 % loss each way."""
    interval_us = -1 if rate_hz <= 0 else int(round(1e6 / rate_hz))
    return command_long(link, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us),
                        timeout_s=timeout_s, on_other=on_other, retries=retries)


def request_data_streams(link, rates_hz: dict[str, float]) -> None:
    """REQUEST_DATA_STREAM (no acknowledgement exists) for the groups holding these messages, at
    the highest rate asked of each group."""
    groups: dict[int, float] = {}
    for name, hz in rates_hz.items():
        s = STREAM_OF.get(name)
        if s is not None:
            groups[s] = max(groups.get(s, 0.0), hz)
    for s, hz in groups.items():
        link.mav.request_data_stream_send(link.target_system or 0, link.target_component or 0,
                                          s, max(1, int(round(hz))), 1)


def send_message_intervals(link, rates_hz: dict[str, float]) -> None:
    """SET_MESSAGE_INTERVAL for each message, without waiting for the acks."""
    for name, hz in rates_hz.items():
        msg_id = getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")
        link.mav.command_long_send(link.target_system or 0, link.target_component or 0,
                                   mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(msg_id),
                                   float(-1 if hz <= 0 else int(round(1e6 / hz))), 0, 0, 0, 0, 0)


def send_default_intervals(link, names) -> None:
    """SET_MESSAGE_INTERVAL 0 (the autopilot's default rate) for each message, without waiting:
    what undoes :func:`send_message_intervals` on exit."""
    for name in names:
        msg_id = getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")
        link.mav.command_long_send(link.target_system or 0, link.target_component or 0,
                                   mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(msg_id), 0.0,
                                   0, 0, 0, 0, 0)


def send_telemetry_request(link, rates_hz: dict[str, float]) -> None:
    """Ask again without waiting for anything (a watchdog's repeat): SET_MESSAGE_INTERVAL for
    each message and REQUEST_DATA_STREAM for their groups."""
    send_message_intervals(link, rates_hz)
    request_data_streams(link, rates_hz)


def request_telemetry(link, rates_hz: dict[str, float], timeout_s: float = 0.5,
                      on_other=None) -> tuple[str, list[str]]:
    """Ask for each message at its rate with SET_MESSAGE_INTERVAL; when the autopilot refuses
    one (an older firmware), REQUEST_DATA_STREAM for the whole set instead. Returns the method
    used ('interval' or 'stream') and the messages whose request was never answered (a lossy
    link: the caller's watchdog asks again when their rate stays low). One unanswered message
    does not stop the others from being asked for."""
    unanswered = []
    for name, hz in rates_hz.items():
        msg_id = getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")
        res = set_message_interval(link, msg_id, hz, timeout_s=timeout_s, on_other=on_other)
        if res is None:
            unanswered.append(name)
        elif res != mavlink2.MAV_RESULT_ACCEPTED:
            request_data_streams(link, rates_hz)
            return "stream", []
    return "interval", unanswered


# --- parameters ------------------------------------------------------------------------------
def _pid(msg) -> str:
    pid = msg.param_id
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "ignore")
    return pid.rstrip("\x00")


#: integer MAV_PARAM_TYPEs -> the struct format their bytes take in a bytewise PARAM_VALUE
_BYTEWISE = {mavlink2.MAV_PARAM_TYPE_UINT8: "<B", mavlink2.MAV_PARAM_TYPE_INT8: "<b",
             mavlink2.MAV_PARAM_TYPE_UINT16: "<H", mavlink2.MAV_PARAM_TYPE_INT16: "<h",
             mavlink2.MAV_PARAM_TYPE_UINT32: "<I", mavlink2.MAV_PARAM_TYPE_INT32: "<i"}


def param_value(m, bytewise: bool = False) -> float:
    """PARAM_VALUE's value. ``bytewise``: the autopilot packs an integer parameter's bytes into
    the float field (PX4: MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), ArduPilot casts it
    (MAVLink's parameter protocol, "Parameter encoding")."""
    fmt = _BYTEWISE.get(m.param_type) if bytewise else None
    if fmt is None:
        return float(m.param_value)
    raw = struct.pack("<f", m.param_value)
    return float(struct.unpack_from(fmt, raw)[0])


def param_read(link, name: str, timeout_s: float = 1.0, on_other=None, retries: int = 5,
               bytewise: bool = False) -> float | None:
    """PARAM_REQUEST_READ ``name``; its value (see :func:`param_value` for ``bytewise``), or None
    when the autopilot has no such parameter or does not answer (ArduPilot does not answer an
    unknown name, so the two look alike).
    Six tries a second apart: at 20 % loss each way a read is lost with probability 0.36, and
    three tries failed together in one run in 20 (seen in CI-like runs)."""
    for _ in range(retries + 1):
        link.mav.param_request_read_send(link.target_system or 0, link.target_component or 0,
                                         name.encode("ascii"), -1)
        m = wait_for(link, lambda m: m.get_type() == "PARAM_VALUE" and _pid(m) == name
                     and _from_target(link, m), timeout_s, on_other)
        if m is not None:
            return param_value(m, bytewise)
    return None


#: after a PARAM_VALUE with another value than ours, how long our own echo is still awaited
KEPT_WAIT_S = 0.3


def param_write(link, name: str, value: float, timeout_s: float = 1.0, on_other=None,
                retries: int = 5) -> float:
    """PARAM_SET and wait for the PARAM_VALUE echo; returns the value the autopilot holds.
    Raises :class:`RequestError` when it does not take the value.

    A PARAM_VALUE of the old value is not a refusal at once: it may be the late answer to an
    earlier read of the same name (a lossy or loaded link; seen in a run at load 10: "kept
    GUID_TIMEOUT=3, refused 1" while the write had been taken). After one, our echo is awaited
    KEPT_WAIT_S more; refused means two tries in a row answered with another value and none
    with ours, or every try that was answered at all (a lost answer on a lossy link)."""
    kept_tries = 0
    kept_last = None
    for _ in range(retries + 1):
        link.mav.param_set_send(link.target_system or 0, link.target_component or 0,
                                name.encode("ascii"), float(value), mavlink2.MAV_PARAM_TYPE_REAL32)
        deadline = time.monotonic() + timeout_s
        kept = None
        while (left := deadline - time.monotonic()) > 0:
            m = wait_for(link, lambda m: m.get_type() == "PARAM_VALUE" and _pid(m) == name
                         and _from_target(link, m), left, on_other)
            if m is None:
                break
            if abs(float(m.param_value) - float(value)) <= 1e-6 * max(1.0, abs(value)):
                return float(m.param_value)
            kept = kept_last = float(m.param_value)
            deadline = min(deadline, time.monotonic() + KEPT_WAIT_S)
        kept_tries = kept_tries + 1 if kept is not None else 0
        if kept_tries >= 2:
            raise RequestError(f"autopilot kept {name}={kept:g}, refused {value:g}")
    if kept_last is not None:
        raise RequestError(f"autopilot kept {name}={kept_last:g}, refused {value:g}")
    raise RequestError(f"no answer setting parameter {name} on {link.url}")


class ParamGuard:
    """Writes parameters and puts the originals back on :meth:`restore` (idempotent; call it in
    a ``finally``)."""

    def __init__(self, link, on_other=None):
        self.link = link
        self.on_other = on_other
        self.saved: dict[str, float] = {}

    def set(self, name: str, value: float, original: float | None = None) -> float:
        if name not in self.saved:
            if original is None:
                original = param_read(self.link, name, on_other=self.on_other)
            if original is None:
                raise RequestError(f"autopilot has no parameter {name}")
            self.saved[name] = original
        return param_write(self.link, name, value, on_other=self.on_other)

    def restore(self) -> list[str]:
        """Write every saved original back; returns the names that could not be restored."""
        failed = []
        for name, v in list(self.saved.items()):
            try:
                param_write(self.link, name, v, on_other=self.on_other)
                del self.saved[name]
            except UserError:
                failed.append(name)
        return failed


# --- modes and arming -------------------------------------------------------------------
def set_mode(link, mode: str, timeout_s: float = 0.5, on_other=None) -> bool:
    """ArduCopter mode by name via MAV_CMD_DO_SET_MODE; True when accepted."""
    num = COPTER_MODES[mode]
    return set_mode_params(link, (mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, num), num,
                           timeout_s=timeout_s, on_other=on_other)


def set_mode_params(link, params, custom_mode: int, timeout_s: float = 0.5, on_other=None) -> bool:
    """MAV_CMD_DO_SET_MODE with ``params`` (param1 base mode, param2.. the autopilot's custom
    mode: ArduCopter's number; PX4's main and sub mode, as MAVSDK sends them); True when
    accepted. Unanswered (an older firmware): SET_MODE with ``custom_mode``, which has no ack,
    and the HEARTBEAT decides."""
    res = command_long(link, mavlink2.MAV_CMD_DO_SET_MODE, tuple(params), timeout_s=timeout_s,
                       on_other=on_other)
    if res is None:
        link.mav.set_mode_send(link.target_system or 0, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                               int(custom_mode))
        hb = wait_for(link, lambda m: m.get_type() == "HEARTBEAT" and link.is_autopilot(m)
                      and _from_target(link, m) and m.custom_mode == custom_mode, timeout_s, on_other)
        return hb is not None
    return res == mavlink2.MAV_RESULT_ACCEPTED


def arm(link, arm_it: bool = True, force: bool = False, timeout_s: float = 0.5, on_other=None) -> int | None:
    """MAV_CMD_COMPONENT_ARM_DISARM; the MAV_RESULT (ArduPilot's force code 21196 when force)."""
    return command_long(link, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM,
                        (1 if arm_it else 0, 21196 if force else 0), timeout_s=timeout_s,
                        on_other=on_other)


def is_armed(hb) -> bool:
    return bool(hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)


#: PX4's px4_custom_mode: main mode in bits 16-23, sub mode (AUTO's) in bits 24-31
PX4_MAIN_MODES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
                  7: "STABILIZED", 8: "RATTITUDE", 9: "SIMPLE"}
PX4_AUTO_MODES = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                  8: "FOLLOW_TARGET", 9: "PRECLAND"}


PX4_MAIN_NUMBERS = {v: k for k, v in PX4_MAIN_MODES.items()}
PX4_AUTO_NUMBERS = {v: k for k, v in PX4_AUTO_MODES.items()}


def px4_mode_numbers(name: str) -> tuple[int, int]:
    """(main mode, sub mode) of a PX4 mode named as :func:`mode_name` names it ("OFFBOARD",
    "POSCTL", "AUTO.LOITER"; sub mode 0 outside AUTO). KeyError for an unknown name."""
    main, _, sub = name.partition(".")
    return PX4_MAIN_NUMBERS[main], (PX4_AUTO_NUMBERS[sub] if sub else 0)


def px4_custom_mode(name: str) -> int:
    """HEARTBEAT custom_mode of a PX4 mode: main << 16 | sub << 24 (px4_custom_mode.h)."""
    main, sub = px4_mode_numbers(name)
    return main << 16 | sub << 24


def is_px4(hb) -> bool:
    return int(getattr(hb, "autopilot", -1)) == mavlink2.MAV_AUTOPILOT_PX4


def mode_name(hb) -> str:
    """The flight mode a HEARTBEAT's custom_mode names: ArduCopter's numbers, or PX4's
    main/sub mode fields when the autopilot is PX4."""
    cm = int(hb.custom_mode)
    if is_px4(hb):
        main, sub = (cm >> 16) & 0xFF, (cm >> 24) & 0xFF
        name = PX4_MAIN_MODES.get(main, f"main mode {main}")
        return f"{name}.{PX4_AUTO_MODES.get(sub, sub)}" if main == 4 and sub else name
    return COPTER_MODE_NAMES.get(cm, str(cm))
