"""mavobs: nonlinear state observers and controllers for quadrotors beside a MAVLink autopilot.

The pure core (``mavobs.model``, ``mavobs.observers``, ``mavobs.controllers``,
``mavobs.trajectories``, ``mavobs.metrics``) imports numpy/scipy only: no MAVLink, no sockets,
no files, no clock. Adapters (``mavobs.mavlink``, ``mavobs.companion``, ``mavobs.replay``) and
the emulator (``sim_vehicle``) sit around it.
"""

__version__ = "0.1.0"
