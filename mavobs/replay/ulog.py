"""PX4 ULog reading through pyulog only (no hand-written ULog parsing), as MAVLink messages.

:func:`read_ulog` parses a ``.ulg`` with pyulog (only the topics of
:data:`~mavobs.replay.ulog_topics.TOPICS`) and yields, in time order, the MAVLink messages PX4's
own mavlink module would stream from those topics (the table in :mod:`mavobs.replay.ulog_topics`),
so that replay's collector and the companion's measurement path
(:mod:`mavobs.mavlink.measurement`) read a ULog exactly as they read a tlog: the same frames,
time pairing, reset detection, phases, scores, CSV, plot and ``--json``.

Time: each topic's ``timestamp`` (microseconds since boot); ``time_boot_ms = timestamp // 1000``
as PX4's streams compute it. The file and its damage: :mod:`mavobs.replay.ulog_file` (pyulog's
verdict, truncation, dropouts); the samples: :mod:`mavobs.replay.ulog_samples` (garbage
timestamps and corrupt quaternions dropped and counted). What a log lacks is said
(``UlogDamage.topics_missing``) with what was used instead. Not a ULog, empty, or without
attitude: one :class:`~mavobs.replay.reader.ReplayError`.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace

import numpy as np

from mavobs.mavlink.estimator_reset import MERGE_S
from mavobs.replay.damage import counted
from mavobs.replay.reader import ReplayError, check_path
from mavobs.replay.ulog_file import NotAULogError, UlogDamage, is_ulog, parse, sniff, why_empty
from mavobs.replay.ulog_samples import (MAX_BOOT_US, euler_from_quat, ms, rates_at, take,
                                        unit_quats)
from mavobs.replay.ulog_topics import ARMED_STATES, LPOS_RESETS, custom_mode, nav_state_name

__all__ = ["NotAULogError", "UlogDamage", "UlogMessage", "UlogRead", "is_ulog", "read_ulog",
           "sniff"]

#: an actuator_motors control (0..1) as PWM: 1000 + 1000 x (where actuator_outputs is absent)
MOTOR_PWM_MIN_US, MOTOR_PWM_SPAN_US = 1000.0, 1000.0
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

MERGE_US = int(MERGE_S * 1e6)
_ANSI_RE = re.compile(r"\x1b\[[0-9;]*m")
_TAG_RE = re.compile(r"^\[[^\]]*\]\s*")


class UlogMessage:
    """A MAVLink message built from ULog topics: its fields as attributes, ``get_type()``,
    ``get_srcSystem()``, ``get_srcComponent()`` (what the collector and the measurement path read)."""

    def __init__(self, mtype: str, sysid: int, compid: int, **fields):
        self._type = mtype
        self._src = (sysid, compid)
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:
        return self._src[0]

    def get_srcComponent(self) -> int:
        return self._src[1]

    def __repr__(self) -> str:
        f = {k: v for k, v in self.__dict__.items() if not k.startswith("_")}
        return f"{self._type}{f}"


@dataclass
class _Stream:
    """One MAVLink message type's samples: sorted key t_us, and a builder of message k."""

    t_us: np.ndarray
    order: int                      # at equal times, lower first
    make: object                    # callable(k) -> UlogMessage


@dataclass
class UlogRead:
    """A parsed ULog: the message streams, and the reset counter changes (t_us, text)."""

    path: str
    sysid: int
    streams: list
    reset_events: list
    n_messages: int = 0

    def messages(self):
        """Every message, in time order (ties: HEARTBEAT, parameters and states first,
        positions before the ATTITUDE of the same time)."""
        keys_t = np.concatenate([s.t_us for s in self.streams]) if self.streams else np.zeros(0)
        keys_o = np.concatenate([np.full(s.t_us.size, s.order) for s in self.streams]) \
            if self.streams else np.zeros(0)
        which = np.concatenate([np.full(s.t_us.size, i) for i, s in enumerate(self.streams)]) \
            if self.streams else np.zeros(0, dtype=int)
        idx = np.concatenate([np.arange(s.t_us.size) for s in self.streams]) \
            if self.streams else np.zeros(0, dtype=int)
        order = np.lexsort((keys_o, keys_t))
        makers = [s.make for s in self.streams]
        for j in order.tolist():
            yield makers[which[j]](int(idx[j]))

    def describe_resets(self, resets: list) -> list:
        """``resets`` (mavobs.mavlink.estimator_reset.Reset) with the cause of each one that
        came from the reset counters replaced by what PX4 reported (which counters, their
        deltas). A counter change belongs to the first reset at most MERGE_S before it (the
        detector merges announcements that close into the reset they follow) or after it."""
        said: list[list[str]] = [[] for _ in resets]
        for t, text in self.reset_events:
            k = next((i for i, r in enumerate(resets) if r.t_us + MERGE_US >= t), None)
            if k is not None:
                said[k].append(text)
        out = []
        for r, texts in zip(resets, said):
            if "reset counter" in r.cause and texts:
                r = replace(r, cause=r.cause.replace(
                    "reset counter", "PX4 reset counter: " + "; ".join(texts)))
            out.append(r)
        return out


def read_ulog(path: str, damage: UlogDamage | None = None) -> UlogRead:
    """Parse the ULog at ``path`` into time-ordered MAVLink message streams (see the module
    docstring). Raises one :class:`ReplayError` for what cannot be replayed; everything else
    is counted into ``damage``."""
    path = str(path)
    check_path(path)
    dmg = damage if damage is not None else UlogDamage(path)
    dmg.file_bytes = os.path.getsize(path)
    u = parse(path, dmg)
    present = sorted({d.name for d in u.data_list})
    params = u.initial_parameters
    streams: list[_Stream] = []
    used, missing = dmg.topics_used, dmg.topics_missing

    status = take(u, "vehicle_status", dmg, ("nav_state", "arming_state"))
    sysid = 1
    if status is not None and "system_id" in status and status["system_id"].size \
            and 1 <= int(status["system_id"][-1]) <= 255:
        sysid = int(status["system_id"][-1])
    elif isinstance(params.get("MAV_SYS_ID"), int) and 1 <= params["MAV_SYS_ID"] <= 255:
        sysid = int(params["MAV_SYS_ID"])
    comp = 1
    mav_type = int(params.get("MAV_TYPE", MAV_TYPE_QUADROTOR) or MAV_TYPE_QUADROTOR)

    def msg(mtype: str, **f) -> UlogMessage:
        return UlogMessage(mtype, sysid, comp, **f)

    # -- attitude and body rates -------------------------------------------------------------
    att = take(u, "vehicle_attitude", dmg, ("q[0]", "q[1]", "q[2]", "q[3]"))
    att_name = "vehicle_attitude"
    if att is None:
        att = take(u, "control_state", dmg, ("q[0]", "q[1]", "q[2]", "q[3]"))
        att_name = "control_state"
        if att is not None:
            missing.append("vehicle_attitude: attitude and rates from control_state (PX4 < 1.7)")
    if att is None or not att["t"].size:
        have = ", ".join(present) or "none"
        raise ReplayError(f"{path}: nothing to replay: no vehicle_attitude (nor control_state) "
                          f"data in this ULog{why_empty(dmg)}; topics with data: {have}")
    att = unit_quats(att, att_name, dmg)
    roll, pitch, yaw = euler_from_quat(att["quat"])
    t_att = att["t"]
    av = take(u, "vehicle_angular_velocity", dmg, ("xyz[0]", "xyz[1]", "xyz[2]"))
    if av is not None and av["t"].size:
        keep = t_att >= av["t"][0]
        if (~keep).any():
            dmg.notes.append(f"{counted(int((~keep).sum()), 'attitude sample')} before the first "
                             f"vehicle_angular_velocity not used")
        t_att, roll, pitch, yaw = t_att[keep], roll[keep], pitch[keep], yaw[keep]
        p, q, r = (rates_at(av["t"], av[f"xyz[{i}]"].astype(float), t_att) for i in range(3))
        used["attitude"] = f"{att_name}.q"
        used["body rates"] = "vehicle_angular_velocity.xyz (interpolated to each attitude sample)"
    elif all(f in att for f in ("rollspeed", "pitchspeed", "yawspeed")):
        p, q, r = (att[f].astype(float) for f in ("rollspeed", "pitchspeed", "yawspeed"))
        used["attitude"] = f"{att_name}.q"
        used["body rates"] = f"{att_name}.rollspeed/pitchspeed/yawspeed"
        missing.append("vehicle_angular_velocity (PX4 < 1.11): body rates from "
                       f"{att_name}.rollspeed/pitchspeed/yawspeed")
    elif all(f in att for f in ("roll_rate", "pitch_rate", "yaw_rate")):
        p, q, r = (att[f].astype(float) for f in ("roll_rate", "pitch_rate", "yaw_rate"))
        used["attitude"] = f"{att_name}.q"
        used["body rates"] = f"{att_name}.roll_rate/pitch_rate/yaw_rate"
        missing.append("vehicle_angular_velocity: body rates from control_state")
    else:
        cs = take(u, "control_state", dmg, ("roll_rate", "pitch_rate", "yaw_rate"))
        if cs is None or not cs["t"].size:
            raise ReplayError(f"{path}: nothing to replay: no body rates in this ULog (no "
                              f"vehicle_angular_velocity, no rates in {att_name}, no control_state)")
        k = np.searchsorted(cs["t"], t_att, side="right") - 1
        keep = k >= 0
        k = k[keep]
        t_att, roll, pitch, yaw = t_att[keep], roll[keep], pitch[keep], yaw[keep]
        p, q, r = (cs[f][k].astype(float) for f in ("roll_rate", "pitch_rate", "yaw_rate"))
        used["attitude"] = f"{att_name}.q"
        used["body rates"] = "control_state.roll_rate/pitch_rate/yaw_rate (the latest)"
        missing.append("vehicle_angular_velocity: body rates from control_state")
    att_ms = ms(t_att)
    streams.append(_Stream(t_att, 5, lambda k: msg(
        "ATTITUDE", time_boot_ms=int(att_ms[k]), roll=float(roll[k]), pitch=float(pitch[k]),
        yaw=float(yaw[k]), rollspeed=float(p[k]), pitchspeed=float(q[k]), yawspeed=float(r[k]))))

    # -- position -------------------------------------------------------------------------------
    events: list[tuple[int, str]] = []
    counters: list[tuple[np.ndarray, np.ndarray]] = []
    lp = take(u, "vehicle_local_position", dmg, ("x", "y", "z", "vx", "vy", "vz"))
    if lp is not None:
        valid = np.ones(lp["t"].size, dtype=bool)
        for f in ("xy_valid", "v_xy_valid"):
            if f in lp:
                valid &= lp[f].astype(bool)
        lt = lp["t"][valid]
        lms = ms(lt)
        cols = [lp[f][valid].astype(float) for f in ("x", "y", "z", "vx", "vy", "vz")]
        streams.append(_Stream(lt, 3, lambda k: msg(
            "LOCAL_POSITION_NED", time_boot_ms=int(lms[k]), x=cols[0][k], y=cols[1][k],
            z=cols[2][k], vx=cols[3][k], vy=cols[4][k], vz=cols[5][k])))
        used["position"] = "vehicle_local_position x, y, z, vx, vy, vz (while xy_valid and v_xy_valid)"
        if not valid.any():
            dmg.notes.append("vehicle_local_position: xy_valid or v_xy_valid never set (no "
                             "horizontal position fix): no position; attitude only")
        elif not valid.all():
            dmg.notes.append(f"vehicle_local_position: {counted(int((~valid).sum()), 'sample')} "
                             f"without a valid horizontal position not used (PX4 does not send "
                             f"them either)")
        for cname, label, deltas, unit in LPOS_RESETS:
            if cname in lp:
                c = lp[cname].astype(np.int64)
                counters.append((lp["t"], c))
                _reset_events(events, lp, cname, label, deltas, unit)
            elif cname != "heading_reset_counter":
                missing.append(f"vehicle_local_position.{cname}")
        if "heading_reset_counter" not in lp:
            missing.append("vehicle_local_position.heading_reset_counter (PX4 < 1.10): heading "
                           "resets from the attitude's quat_reset_counter and yaw steps only")
    else:
        gp = take(u, "vehicle_global_position", dmg, ("lat", "lon", "alt", "vel_n", "vel_e", "vel_d"))
        if gp is not None:
            gms = ms(gp["t"])
            g = [gp[f].astype(float) for f in ("lat", "lon", "alt", "vel_n", "vel_e", "vel_d")]
            streams.append(_Stream(gp["t"], 3, lambda k: msg(
                "GLOBAL_POSITION_INT", time_boot_ms=int(gms[k]), lat=int(round(g[0][k] * 1e7)),
                lon=int(round(g[1][k] * 1e7)), alt=int(round(g[2][k] * 1000)), relative_alt=0,
                vx=int(round(g[3][k] * 100)), vy=int(round(g[4][k] * 100)),
                vz=int(round(g[5][k] * 100)), hdg=65535)))
            used["position"] = "vehicle_global_position lat, lon, alt, vel_n/e/d"
            missing.append("vehicle_local_position: position from vehicle_global_position")
        else:
            missing.append("vehicle_local_position and vehicle_global_position: no position; "
                           "attitude only")
    if "quat_reset_counter" in att:
        c = att["quat_reset_counter"].astype(np.int64)
        counters.append((att["t"], c))
        _reset_events(events, att, "quat_reset_counter", f"{att_name} quaternion",
                      tuple(f"delta_q_reset[{i}]" for i in range(4)) if "delta_q_reset[0]" in att
                      else (), "")
    if counters:
        _counter_stream(streams, counters, msg)
    events.sort()

    # -- phases ----------------------------------------------------------------------------------
    if status is not None:
        st_t = status["t"]
        nav = status["nav_state"].astype(int)
        armed = np.isin(status["arming_state"].astype(int), ARMED_STATES)
        streams.append(_Stream(st_t, 0, lambda k: msg(
            "HEARTBEAT", type=mav_type, autopilot=MAV_AUTOPILOT_PX4,
            base_mode=MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | (MAV_MODE_FLAG_SAFETY_ARMED if armed[k] else 0),
            custom_mode=custom_mode(nav[k]), system_status=4, mavlink_version=3,
            mode_name=nav_state_name(nav[k]))))
        used["armed, modes"] = "vehicle_status.arming_state, nav_state"
    else:
        missing.append("vehicle_status: armed state and modes unknown (every sample counted armed)")
    ld = take(u, "vehicle_land_detected", dmg, ("landed",))
    if ld is not None:
        landed = ld["landed"].astype(bool)
        streams.append(_Stream(ld["t"], 1, lambda k: msg(
            "EXTENDED_SYS_STATE", vtol_state=0, landed_state=1 if landed[k] else 2)))
        used["landed"] = "vehicle_land_detected.landed"
    else:
        missing.append("vehicle_land_detected: landed / in air from the height and speed")
    texts = [(int(m.timestamp), _text(m.message)) for m in u.logged_messages]
    texts = [(t, s) for t, s in texts if s and 0 <= t <= MAX_BOOT_US]
    if texts:
        tt = np.array([t for t, _ in texts], dtype=np.int64)
        streams.append(_Stream(tt, 2, lambda k: msg("STATUSTEXT", severity=6, text=texts[k][1])))

    # -- inputs ------------------------------------------------------------------------------------
    ao = take(u, "actuator_outputs", dmg, tuple(f"output[{i}]" for i in range(4)))
    if ao is not None:
        pwm = np.stack([ao[f"output[{i}]"].astype(float) for i in range(4)], axis=1)
        ams = ms(ao["t"])
        streams.append(_Stream(ao["t"], 4, lambda k: _servo(msg, ams[k], pwm[k])))
        used["motor outputs"] = "actuator_outputs output[0..3] (PWM us)"
    else:
        am = take(u, "actuator_motors", dmg, tuple(f"control[{i}]" for i in range(4)))
        if am is not None:
            ctl = np.stack([am[f"control[{i}]"].astype(float) for i in range(4)], axis=1)
            pwm = MOTOR_PWM_MIN_US + MOTOR_PWM_SPAN_US * np.clip(np.nan_to_num(ctl), 0.0, 1.0)
            ams = ms(am["t"])
            streams.append(_Stream(am["t"], 4, lambda k: _servo(msg, ams[k], pwm[k])))
            used["motor outputs"] = "actuator_motors control[0..3] as 1000 + 1000 x us"
            missing.append("actuator_outputs: motor outputs from actuator_motors")
        else:
            missing.append("actuator_outputs and actuator_motors: no motor outputs")
    sp = take(u, "vehicle_attitude_setpoint", dmg)
    if sp is not None and ("thrust_body[2]" in sp or "thrust" in sp):
        thr = -sp["thrust_body[2]"].astype(float) if "thrust_body[2]" in sp \
            else sp["thrust"].astype(float)
        sms = ms(sp["t"])
        streams.append(_Stream(sp["t"], 4, lambda k: msg(
            "ATTITUDE_TARGET", time_boot_ms=int(sms[k]), thrust=float(thr[k]), type_mask=0)))
        used["thrust setpoint"] = "vehicle_attitude_setpoint " + (
            "-thrust_body[2]" if "thrust_body[2]" in sp else "thrust")
    fac = params.get("THR_MDL_FAC")
    if isinstance(fac, (int, float)) and math.isfinite(fac):
        t0 = np.array([int(u.start_timestamp)], dtype=np.int64)
        streams.append(_Stream(t0, 0, lambda k: msg(
            "PARAM_VALUE", param_id="THR_MDL_FAC", param_value=float(fac), param_type=9,
            param_count=1, param_index=0)))

    dmg.decoded = dmg.records - sum(dmg.garbage_stamps.values()) - sum(dmg.bad_quats.values())
    tmax = max(int(s.t_us.max()) for s in streams if s.t_us.size)
    tmin = min(int(s.t_us.min()) for s in streams if s.t_us.size)
    dmg.span_s = (tmax - tmin) / 1e6
    return UlogRead(path, sysid, streams, events, n_messages=int(sum(s.t_us.size for s in streams)))


def _text(message: str) -> str:
    """A PX4 logged message as its STATUSTEXT: no '[module]' tag, colour codes or tabs."""
    s = _ANSI_RE.sub("", str(message)).replace("\t", " ").strip()
    return _TAG_RE.sub("", s).strip()


def _servo(msg, t_ms, pwm) -> UlogMessage:
    return msg("SERVO_OUTPUT_RAW", time_usec=int(t_ms) * 1000, port=0,
               servo1_raw=int(round(pwm[0])) if math.isfinite(pwm[0]) else 0,
               servo2_raw=int(round(pwm[1])) if math.isfinite(pwm[1]) else 0,
               servo3_raw=int(round(pwm[2])) if math.isfinite(pwm[2]) else 0,
               servo4_raw=int(round(pwm[3])) if math.isfinite(pwm[3]) else 0)


def _reset_events(events: list, d: dict, cname: str, label: str, deltas: tuple, unit: str) -> None:
    """(t_us, text) for each change of counter ``cname`` in topic data ``d``."""
    c = d[cname].astype(np.int64)
    for k in (np.flatnonzero(np.diff(c) != 0) + 1).tolist():
        vals = [float(d[f][k]) for f in deltas if f in d]
        if unit == "rad" and vals:
            size = f" (delta {math.degrees(vals[0]):+.1f} deg)"
        elif unit and vals:
            size = f" (delta {math.hypot(*vals) if len(vals) > 1 else vals[0]:+.2f} {unit})"
        else:
            size = ""
        events.append((int(d["t"][k]), f"{label} {int(c[k - 1])}->{int(c[k])}{size}"))


def _counter_stream(streams: list, counters: list, msg) -> None:
    """One ODOMETRY-like stream whose reset_counter is the running sum of every counter's
    increments (each counter is a uint8 in PX4: it wraps at 256), one message where it changes."""
    t_all = np.unique(np.concatenate([t for t, _ in counters]))
    total = np.zeros(t_all.size, dtype=np.int64)
    for t, c in counters:
        if not t.size:
            continue
        inc = np.concatenate([[0], np.diff(c) % 256])
        cum = np.cumsum(inc)
        k = np.searchsorted(t, t_all, side="right") - 1
        total += np.where(k >= 0, cum[np.clip(k, 0, None)], 0)
    change = np.concatenate([[True], np.diff(total) != 0])
    tt, tc = t_all[change], total[change]
    streams.append(_Stream(tt, 1, lambda k: msg("ODOMETRY", reset_counter=int(tc[k]))))
