"""GA tuning of controller gains (paper 2, section 4.1): a batched plant and a batched SMC so
a whole generation is simulated in one numpy pass per step, the eq. 29 cost, and the PyGAD
driver. ``mavobs tune smc`` (mavobs/commands/tune.py) is the command line."""

from mavobs.tune.cost import Scenario, population_cost
from mavobs.tune.ga import GaResult, gains_toml, tune_smc

__all__ = ["Scenario", "population_cost", "tune_smc", "GaResult", "gains_toml"]
