"""Sample logs shipped with the package (package data, found with importlib.resources).

- ``sim-guided-20hz.tlog``: 30 s of sim_vehicle in GUIDED (take-off, three waypoints), telemetry
  at 20 Hz (ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, SERVO_OUTPUT_RAW), noise seed 1;
  ``sim-guided-20hz-truth.csv`` is its true state. Recorded by ``tests/data/record_sim.py``; it
  is ``mavobs bench replay``'s default log and the golden replay's input.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

#: the folder of the shipped sample logs (a real directory: the package is installed unzipped)
SAMPLE_DIR = Path(str(files(__name__)))
SAMPLE_TLOG = SAMPLE_DIR / "sim-guided-20hz.tlog"
SAMPLE_TRUTH = SAMPLE_DIR / "sim-guided-20hz-truth.csv"
