"""The four papers' experiments, in-process on the plant (no MAVLink). One module per paper,
each with ``run(seed=0, quick=False, config=None) -> Outcome`` (claims, tables, runs) and
``plot(outcome, out_dir) -> list[Path]``. Scenario parameters: configs/experiments/<name>.toml.
"""

from __future__ import annotations

import importlib

#: experiment name -> (module, one-line title)
EXPERIMENTS = {
    "ireaco2013": "HGO / SMO + backstepping, point-to-point under a 6 N z gust (paper 1)",
    "ekbf_smc": "EKBF + sliding-mode control with Table 2 gains, from pi/4 attitudes (paper 2)",
    "iecon2006": "discrete controller-observer on a helix at Ts = 1/14 s, 5 % noise (paper 3)",
    "smfo2023": "SMCO vs fractional SMFO disturbance reconstruction, Table 3 (paper 4)",
}


def get(name: str):
    """The experiment module ``name`` (one of :data:`EXPERIMENTS`)."""
    return importlib.import_module(f"mavobs.experiments.{name}")
