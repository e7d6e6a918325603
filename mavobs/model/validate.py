"""What the core's frozen config dataclasses raise and check with in ``__post_init__``: the
error type and per-axis vectors. Pure: the loader (:mod:`mavobs.config`, the edge) reads the
files and builds the dataclasses; it re-exports :class:`ConfigError`."""

from __future__ import annotations

import numpy as np

from mavobs.errors import UserError


class ConfigError(UserError, ValueError):
    """A config file or value a user supplied is wrong; the message is one clear line."""


def as_array(values, n: int, where: str) -> np.ndarray:
    """A length-``n`` float vector from a scalar or a sequence (per-axis gains)."""
    a = np.asarray(values, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ConfigError(f"{where}: expected {n} values, got shape {a.shape}")
    return a
