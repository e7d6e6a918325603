"""The one state layout of mavobs: the only module where state and input indices are written.

Model frame ("z-up"): world axes x north, y west, z up (NWU); body axes x forward, y left,
z up (FLU). Euler angles are Z-Y-X (yaw psi, then pitch theta, then roll phi), as in the papers
(paper 1 eq. 1). MAVLink's NED/FRD is converted in ``mavobs.mavlink.frames`` and nowhere else.

State vector ``x``, shape (12,), SI units::

    index  name     unit    block
    0..2   x, y, z  m       POS    position, world NWU
    3..5   vx,vy,vz m/s     VEL    velocity, world NWU
    6..8   phi,theta,psi rad ATT   Euler angles Z-Y-X
    9..11  dphi,dtheta,dpsi rad/s  RATE   Euler-angle rates (not body rates; see frames)

Input vector ``u``, shape (5,)::

    0      thrust_n       N      total rotor thrust U1 along body z
    1..3   tau_nm         N m    body torques about x, y, z (paper's U2, U3 times arm l; U4)
    4      omega_r        rad/s  rotor speed residual Om = w2 + w4 - w1 - w3 (gyroscopic term)

The papers write the inputs with U2, U3 as force differences multiplied by ``l`` inside the
dynamics (paper 1 eq. 13, b1 = l/Ix); here torques are carried, so a paper law's U2 becomes
``l * U2`` at its edge.

Each paper orders the state its own way; ``to_paper`` / ``from_paper`` convert at the edge.
"""

from __future__ import annotations

import numpy as np

N_STATE = 12
N_INPUT = 5

# --- state blocks ---------------------------------------------------------------------------
POS = slice(0, 3)
VEL = slice(3, 6)
ATT = slice(6, 9)
RATE = slice(9, 12)

X, Y, Z = 0, 1, 2
VX, VY, VZ = 3, 4, 5
PHI, THETA, PSI = 6, 7, 8
DPHI, DTHETA, DPSI = 9, 10, 11

STATE_NAMES = (
    "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi",
)
STATE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s")

# Second-order channels: (configuration index, its rate index). Each observer of papers 1 and 3
# treats the state as six (q, dq) pairs.
CHANNELS = (
    (PHI, DPHI), (THETA, DTHETA), (PSI, DPSI), (X, VX), (Y, VY), (Z, VZ),
)
CONFIG_IDX = np.array([c[0] for c in CHANNELS])  # phi, theta, psi, x, y, z
RATE_IDX = np.array([c[1] for c in CHANNELS])

# --- inputs ------------------------------------------------------------------------------
U_THRUST = 0
U_TAU = slice(1, 4)
U_TAU_X, U_TAU_Y, U_TAU_Z = 1, 2, 3
U_OMEGA_R = 4
INPUT_NAMES = ("thrust_n", "tau_x_nm", "tau_y_nm", "tau_z_nm", "omega_r_rad_s")

# --- measurement masks ---------------------------------------------------------------------
#: angles and positions measured, rates and velocities estimated (papers 1 and 3).
MASK_POSE = np.zeros(N_STATE, dtype=bool)
MASK_POSE[POS] = True
MASK_POSE[ATT] = True
#: every state measured (papers 2 and 4: C = H = I12).
MASK_FULL = np.ones(N_STATE, dtype=bool)

MASKS = {"pose": MASK_POSE, "full": MASK_FULL}

# --- the papers' own orders ----------------------------------------------------------------
#: paper 1 (ireaco2013, eq. 12) and paper 4 (smfo2023, eq. 5):
#: [phi, dphi, theta, dtheta, psi, dpsi, x, dx, y, dy, z, dz]
ORDER_IREACO2013 = np.array([PHI, DPHI, THETA, DTHETA, PSI, DPSI, X, VX, Y, VY, Z, VZ])
ORDER_SMFO2023 = ORDER_IREACO2013
#: paper 2 (ekbf_smc, eq. 6/17): [x, dx, y, dy, z, dz, phi, dphi, theta, dtheta, psi, dpsi]
ORDER_EKBF_SMC = np.array([X, VX, Y, VY, Z, VZ, PHI, DPHI, THETA, DTHETA, PSI, DPSI])
#: paper 3 (iecon2006): q = [X, Y, Z, psi, theta, phi] then their rates
ORDER_IECON2006 = np.array([X, Y, Z, PSI, THETA, PHI, VX, VY, VZ, DPSI, DTHETA, DPHI])

PAPER_ORDERS = {
    "ireaco2013": ORDER_IREACO2013,
    "ekbf_smc": ORDER_EKBF_SMC,
    "iecon2006": ORDER_IECON2006,
    "smfo2023": ORDER_SMFO2023,
}


def to_paper(x: np.ndarray, paper: str) -> np.ndarray:
    """Reorder a mavobs state (..., 12) into ``paper``'s own order (last axis)."""
    return np.asarray(x)[..., PAPER_ORDERS[paper]]


def from_paper(xp: np.ndarray, paper: str) -> np.ndarray:
    """Inverse of :func:`to_paper`: a paper-ordered vector (..., 12) into mavobs order."""
    xp = np.asarray(xp)
    out = np.empty_like(xp)
    out[..., PAPER_ORDERS[paper]] = xp
    return out


def paper_matrix_to_mavobs(m: np.ndarray, paper: str) -> np.ndarray:
    """A 12x12 matrix (gain, covariance) written in ``paper``'s order, into mavobs order."""
    order = PAPER_ORDERS[paper]
    out = np.empty_like(np.asarray(m, dtype=float))
    out[np.ix_(order, order)] = m
    return out


def zero_state() -> np.ndarray:
    return np.zeros(N_STATE)


def hover_state(pos_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> np.ndarray:
    """State at rest at ``pos_m`` (world NWU) with heading ``yaw_rad``."""
    x = np.zeros(N_STATE)
    x[POS] = pos_m
    x[PSI] = yaw_rad
    return x
