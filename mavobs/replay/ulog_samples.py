"""ULog topic samples made fit for the measurement path: garbage timestamps and corrupt
quaternions dropped (and counted), quaternions as Euler angles, body rates at the attitude's time.

A timestamp beyond :data:`MAX_BOOT_US`, or further than :data:`GARBAGE_STEP_US` from both
neighbours' (a damaged timestamp in a corrupt data section), is garbage; a quaternion whose norm
is off 1 by more than :data:`QUAT_NORM_TOL` is corrupt (PX4 publishes unit quaternions).
"""

from __future__ import annotations

import numpy as np

from mavobs.replay.ulog_file import UlogDamage

#: a timestamp beyond this (30 days of boot time, us) is garbage
MAX_BOOT_US = 30 * 24 * 3600 * 10**6
#: a sample whose timestamp is this far (us) from both neighbours' is garbage (its bytes damaged)
GARBAGE_STEP_US = 60 * 10**6
#: body rates are interpolated between logged samples at most this far apart (us)
RATE_BRACKET_US = 50_000
#: |q| - 1 beyond this: a corrupt quaternion
QUAT_NORM_TOL = 1e-3


def euler_from_quat(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z-Y-X Euler angles (roll, pitch, yaw, rad) of unit quaternions q (N, 4) [w, x, y, z]
    (FRD in NED, PX4's vehicle_attitude.q), as PX4's matrix::Eulerf of the rotation matrix."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), w * w - x * x - y * y + z * z)
    pitch = np.arcsin(np.clip(2 * (w * y - x * z), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), w * w + x * x - y * y - z * z)
    return roll, pitch, yaw


def dataset(u, name: str):
    """The data (dict of arrays) of instance 0 of topic ``name``, or None."""
    for d in u.data_list:
        if d.name == name and d.multi_id == 0:
            return d.data
    return None


def _good(t: np.ndarray) -> np.ndarray:
    """(N,) bool: timestamps that are not garbage (see the module docstring)."""
    tf = t.astype(float)
    ok = (tf >= 0) & (tf <= MAX_BOOT_US)
    if tf.size >= 3:
        prev = np.abs(np.diff(tf, prepend=tf[0]))
        nxt = np.abs(np.diff(tf, append=tf[-1]))
        prev[0] = nxt[0]
        nxt[-1] = prev[-1]
        ok &= ~((prev > GARBAGE_STEP_US) & (nxt > GARBAGE_STEP_US))
    return ok


def take(u, name: str, dmg: UlogDamage, fields: tuple[str, ...] = ()):
    """Topic ``name``'s samples with good timestamps and every field of ``fields``: a dict of
    arrays with 't' (int64 us); None when the topic (or a field) is not in the log."""
    d = dataset(u, name)
    if d is None or any(f not in d for f in fields):
        return None
    t = d["timestamp"]
    ok = _good(t)
    dmg.records += int(t.size)
    bad = int((~ok).sum())
    if bad:
        dmg.garbage_stamps[name] += bad
    out = {k: v[ok] for k, v in d.items()}
    out["t"] = out["timestamp"].astype(np.int64)
    return out


def unit_quats(d: dict, name: str, dmg: UlogDamage) -> dict:
    q = np.stack([d[f"q[{i}]"].astype(float) for i in range(4)], axis=1)
    norm = np.linalg.norm(q, axis=1)
    with np.errstate(invalid="ignore"):
        ok = np.abs(norm - 1.0) <= QUAT_NORM_TOL
    if (~ok).any():
        dmg.bad_quats[name] += int((~ok).sum())
    out = {k: v[ok] for k, v in d.items()}
    out["quat"] = q[ok] / norm[ok, None]
    return out


def rates_at(t_src: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``v`` (sampled at ``t_src``, us) at times ``t``: linear between the two logged samples
    around each time when they are at most RATE_BRACKET_US apart, else the latest before it.

    The logger keeps only some of vehicle_angular_velocity's samples; PX4's ATTITUDE stream
    sends the newest one published, which the log may not hold: interpolated to the attitude's
    timestamp, the rate is closer to the same flight's tlog than the latest logged one
    (docs/ulog_replay.md)."""
    k = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, t_src.size - 1)
    out = v[k].copy()
    nxt = np.minimum(k + 1, t_src.size - 1)
    span = (t_src[nxt] - t_src[k]).astype(float)
    inner = (nxt > k) & (span <= RATE_BRACKET_US) & (t >= t_src[k])
    w = np.where(inner, (t - t_src[k]) / np.where(span > 0, span, 1.0), 0.0)
    out[inner] = v[k][inner] + w[inner] * (v[nxt][inner] - v[k][inner])
    return out


def ms(t: np.ndarray) -> np.ndarray:
    return t // 1000


