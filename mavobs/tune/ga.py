"""Genetic-algorithm tuning of paper 2's 12 SMC parameters (section 4.1, eq. 29).

Library: PyGAD (3.x). Reasons: it is a maintained GA library whose ``fitness_batch_size``
hands a whole generation to one fitness call, which is what lets us simulate the population in
one vectorised numpy pass per step (:mod:`mavobs.tune.cost`); it caches the fitness of
unchanged solutions (elites), is seeded by ``random_seed``, takes bounded gene spaces, and has
process-parallel evaluation. DEAP is more flexible but needs the operators, the
loop and the statistics written by hand, and evaluates individual by individual through
``map``; scipy's differential_evolution is not a GA (the paper's method) although it would also
accept a vectorised objective.

Parallel evaluation goes through the sweeps' Dask engine (:mod:`mavobs.sweep.engine`): with an
``engine`` each generation is cut into one chunk per worker, the chunks are evaluated as Dask
tasks (on an embedded local cluster, ``--workers N``, or a scheduler's workers,
``--scheduler``) and put back in order. A candidate's cost does not depend on the chunk it is
in, so the result is the serial run's. Without an engine everything runs in this process.

Settings: tournament selection (K = 3), uniform crossover, random mutation inside the gene
bounds, two elites kept. The first individual of the initial population is the base config's
gains (Table 2 by default), so the result is never worse than the gains we start from.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from mavobs.controllers.smc import PARAM_NAMES, SmcConfig
from mavobs.model.params import VehicleParams
from mavobs.tune.cost import Scenario, population_cost

#: gene bounds: alpha (surface slopes, 1/s), K (switching gains, rad/s^2 or m/s^2)
ALPHA_BOUNDS = (0.2, 10.0)
K_BOUNDS = (0.1, 20.0)


@dataclass(frozen=True)
class GaResult:
    params: np.ndarray          # (12,) best alpha, k
    cost: float                 # its J
    base_cost: float            # J of the base gains
    history: tuple[float, ...]  # best J after each generation
    wall_s: float
    cpu_s: float               # this process's CPU time (wall minus waiting for a core)
    evaluations: int


class _Progress:
    """The per-generation callback: best cost history and a tqdm bar. PyGAD pickles the GA
    (callbacks included) for its worker processes; the bar holds the terminal's stream and
    cannot go, so a pickled copy has none (only the main process calls back)."""

    def __init__(self, generations: int, enabled: bool):
        from tqdm import tqdm
        self.history: list[float] = []
        self._bar = tqdm(total=generations, desc="tune smc", unit="gen", disable=not enabled,
                         leave=False)

    def on_generation(self, ga) -> None:
        best = -float(np.max(ga.last_generation_fitness))
        self.history.append(best)
        if self._bar is not None:
            self._bar.set_postfix(J=f"{best:.4g}")
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __getstate__(self):
        return {"history": [], "_bar": None}


def tune_smc(base: SmcConfig, vehicle: VehicleParams, scenario: Scenario, generations: int,
             population: int, seed: int, workers: int = 1, progress: bool = True,
             engine=None) -> GaResult:
    """Run the GA; returns the best parameters and the cost history. ``engine`` (a started
    :class:`mavobs.sweep.engine.Engine`) evaluates each generation on its workers; without one
    ``workers`` > 1 uses PyGAD's own process pool."""
    import pygad

    if generations < 1 or population < 2:
        raise ValueError("need generations >= 1 and population >= 2")
    rng = np.random.default_rng(seed)
    lo = np.array([ALPHA_BOUNDS[0]] * 6 + [K_BOUNDS[0]] * 6)
    hi = np.array([ALPHA_BOUNDS[1]] * 6 + [K_BOUNDS[1]] * 6)
    init = rng.uniform(lo, hi, size=(population, 12))
    init[0] = np.clip(base.params, lo, hi)
    workers = max(1, int(workers))
    batch = population if workers == 1 or engine is not None else math.ceil(population / workers)

    def fitness(ga, solutions, idx):
        sols = np.atleast_2d(solutions)
        if engine is None:
            return -population_cost(sols, base, vehicle, scenario)
        return -_on_engine(engine, sols, base, vehicle, scenario)

    progress_ = _Progress(generations, progress)
    history = progress_.history
    t0 = time.perf_counter()
    c0 = time.process_time()
    ga = pygad.GA(
        num_generations=generations, num_parents_mating=max(2, population // 2),
        fitness_func=fitness, fitness_batch_size=batch, initial_population=init,
        gene_type=float, gene_space=[{"low": float(a), "high": float(b)} for a, b in zip(lo, hi)],
        parent_selection_type="tournament", K_tournament=3, keep_elitism=min(2, population - 1),
        crossover_type="uniform", mutation_type="random", mutation_probability=0.15,
        random_seed=seed, on_generation=progress_.on_generation, suppress_warnings=True,
        parallel_processing=None if workers == 1 or engine is not None else ["process", workers],
    )
    try:
        ga.run()
    finally:
        progress_.close()
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    sol, fit, _ = ga.best_solution(pop_fitness=ga.last_generation_fitness)
    base_cost = float(population_cost(base.params[None, :], base, vehicle, scenario)[0])
    return GaResult(params=np.asarray(sol, dtype=float), cost=-float(fit), base_cost=base_cost,
                    history=tuple(history), wall_s=wall, cpu_s=cpu,
                    evaluations=int(ga.num_fitness_evaluations))


def _on_engine(engine, solutions: np.ndarray, base, vehicle, scenario) -> np.ndarray:
    """population_cost of ``solutions`` (N, 12), one chunk per worker of ``engine``, in order."""
    n = max(1, engine.n_workers())
    chunks = [c for c in np.array_split(solutions, min(n, len(solutions))) if len(c)]
    futures = [engine.client.submit(population_cost, c, base, vehicle, scenario, pure=False,
                                    retries=2) for c in chunks]
    return np.concatenate(engine.client.gather(futures))


def gains_toml(cfg: SmcConfig, result: GaResult, vehicle: VehicleParams, scenario: Scenario,
               generations: int, population: int, seed: int) -> str:
    """A gains file for ``make_controller("smc", ..., FILE)``: the base config with the tuned
    alpha and k, and the run's provenance in comments and ``notes``."""
    a = ", ".join(f"{v:.6g}" for v in result.params[:6])
    k = ", ".join(f"{v:.6g}" for v in result.params[6:])
    bl = ", ".join(f"{v:.6g}" for v in cfg.boundary_layer)
    lim = cfg.limits
    return f"""# SMC gains tuned by `mavobs tune smc` (GA, PyGAD), paper 2 eq. 29 cost.
# vehicle {vehicle.name}; {generations} generations x {population}; seed {seed};
# scenario: start rotational states {scenario.start_rot:.6g}, target {list(scenario.target_m)},
# {scenario.duration_s:g} s at dt {scenario.dt_s:g} s. J = {result.cost:.6g} (base gains: {result.base_cost:.6g}).
# channel order (roll, pitch, yaw, z, x, y): {', '.join(PARAM_NAMES)}
controller = "smc"
source = "mavobs tune smc --generations {generations} --population {population} --seed {seed} --vehicle {vehicle.name}"
notes = "J {result.cost:.6g} vs base {result.base_cost:.6g}; wall {result.wall_s:.1f} s, CPU {result.cpu_s:.1f} s; {result.evaluations} evaluations"
alpha = [{a}]
k = [{k}]
switching = "{cfg.switching}"
boundary_layer = [{bl}]
att_filter_rad_s = {cfg.att_filter_rad_s:.6g}

[limits]
max_tilt_deg = {lim.max_tilt_deg:.6g}
thrust_min_frac = {lim.thrust_min_frac:.6g}
thrust_max_frac = {lim.thrust_max_frac:.6g}
"""
