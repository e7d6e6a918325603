"""Paper 2's eq. 29 cost J around Table 2, for the claim "Table 2 holds the GA-tuned
parameters" (Sec. 4.1, Table 2): J at the gains in use, at each of their 12 entries moved by
+-``perturb`` (one at a time, 24 sets) and at the project's GA result
(configs/controllers/smc_ga.toml), in one batched pass of :func:`mavobs.tune.cost.population_cost`
(the plant and SMC the GA itself uses: state feedback, no noise, RK4 at ``dt_s``).

A GA optimum of J cannot be beaten by a small move of one of its genes nor by another GA's
result on the same J; that is what the perturbations and the GA result test, without a GA run
(a 50 x 50 one takes about 40 s, see smc_ga.toml)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs.controllers import load_controller_config
from mavobs.controllers.smc import PARAM_NAMES
from mavobs.model.state import from_paper
from mavobs.tune import cost

#: the covariances of Sec. 5 (Q = R = diag(1e-4 I7, 1e-3 I5), paper order) that eq. 29 names
PAPER_DIAG = (1e-4,) * 7 + (1e-3,) * 5
#: the project's GA result for its own weights (`mavobs tune smc`, tune/cost.py)
GA_GAINS = "smc_ga"


@dataclass(frozen=True)
class JScenario(cost.Scenario):
    """:class:`mavobs.tune.cost.Scenario` with the angles at ``start_rot`` and the angular
    rates at ``rate_start`` (rad/s) instead of both at ``start_rot``."""

    rate_start: float = 0.0

    def x0(self) -> np.ndarray:
        x = np.zeros(12)
        x[6:9] = self.start_rot
        x[9:12] = self.rate_start
        return x


def paper_weights(effort_weight: float) -> dict:
    """eq. 29's R (mavobs order: the paper's diag(1e-4 I7, 1e-3 I5) reordered) and Q =
    ``effort_weight`` I4 on the wrench beyond hover [U1 - m g, tau_x, tau_y, tau_z]."""
    r = from_paper(np.asarray(PAPER_DIAG), "ekbf_smc")
    return {"r_diag": tuple(float(v) for v in r), "q_diag": (float(effort_weight),) * 4}


def candidates(params: np.ndarray, perturb: float) -> tuple[np.ndarray, list[str]]:
    """(N, 12) gain sets and their names: ``params``, then each entry times (1 -+ perturb)."""
    rows, names = [np.asarray(params, dtype=float)], ["base"]
    for i, name in enumerate(PARAM_NAMES):
        for sgn in (-1.0, 1.0):
            p = rows[0].copy()
            p[i] *= 1.0 + sgn * perturb
            rows.append(p)
            names.append(f"{name} {'-' if sgn < 0 else '+'}{perturb:.0%}")
    return np.array(rows), names


def evaluate(vehicle, gains, scenario: JScenario, perturb: float) -> dict:
    """J of the gains in use (``gains``: None = Table 2's smc.toml), of its 24 one-at-a-time
    perturbations and of the GA result, on ``scenario`` (weights, start, duration)."""
    base = load_controller_config("smc", gains)
    ga = load_controller_config("smc", GA_GAINS)
    P, names = candidates(base.params, perturb)
    P = np.vstack([P, ga.params[None, :]])
    J = cost.population_cost(P, base, vehicle, scenario)
    jp = J[1:-1]
    i = int(np.argmin(jp))
    return {"J_base": float(J[0]), "J_ga": float(J[-1]), "J_perturbed": jp.tolist(),
            "best_perturbed": float(jp[i]), "best_perturbed_name": names[1 + i],
            "n_lower": int(np.sum(jp < J[0])), "n_perturbed": int(jp.size)}


def project_weights(vehicle, gains, scenario: JScenario) -> dict:
    """J of the gains in use and of smc_ga.toml with the project's own weights (tune/cost.py
    defaults, the J smc_ga.toml was tuned on), on the same start."""
    base = load_controller_config("smc", gains)
    ga = load_controller_config("smc", GA_GAINS)
    d = cost.Scenario()
    sc = JScenario(target_m=scenario.target_m, start_rot=scenario.start_rot,
                   rate_start=scenario.rate_start, duration_s=scenario.duration_s,
                   dt_s=scenario.dt_s, r_diag=d.r_diag, q_diag=d.q_diag)
    J = cost.population_cost(np.vstack([base.params, ga.params]), base, vehicle, sc)
    return {"J_base": float(J[0]), "J_ga": float(J[1])}
