# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The paper's kinematic optimization (Section 4), with scipy's SLSQP as the
counterpart of MATLAB's fmincon SQP.

Design variables are the six kinematics of Table 3 (any subset, named as in
the ``kinematics`` section, in edge units), scaled to [0, 1] over their
bounds. Every design point costs one cycle evaluation of the model: the
objective, every constraint and the forward-difference Jacobian of all of
them come from one cache keyed by the point.

Constraints, each written as g >= 0 and scaled by the weight W (forces) or
W*U (powers) so that all are of order one:

* ``lift``: L/W - min_lift_to_weight (the paper's L >= W);
* ``efficiency_low``, ``efficiency_high``: the paper's 0 < eta < 1 as
  margin*P <= T*U <= (1 - margin)*P, smooth where P passes zero and
  infeasible for P <= 0;
* ``thrust`` (objectives ``min_power`` and ``max_efficiency``): T >= the body
  drag 0.5*rho*U^2*CdA, so that the point can be flown level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from orni_aero.aero.model import CycleResult
from orni_aero.aircraft import (
    body_drag,
    kinematics_from_values,
    model_from_config,
    performance,
    stroke_from_config,
)
from orni_aero.config import DESIGN_VARIABLES, Config, stroke_reach_deg

#: Scaled distance from a bound under which the bound is reported active
#: (SLSQP lands on bounds exactly).
ACTIVE_BOUND_TOLERANCE = 1e-6
#: Scaled slack (0.5 % of the weight, or of W*U) under which a constraint is
#: reported active: on this step-wise problem (the stall switch) SLSQP stops
#: short of the constraint by up to a few tenths of a per cent.
ACTIVE_CONSTRAINT_TOLERANCE = 5e-3
#: A constraint is met when g >= -FEASIBILITY_TOLERANCE (scaled).
FEASIBILITY_TOLERANCE = 1e-6
#: Forward-difference step in scaled variables (1 % of each range). Far larger
#: than round-off needs: the hard stall switch makes the means step-wise at the
#: scale of one strip-instant, and a smaller step reads those steps as slopes
#: (at 0.1 % SLSQP fails to trim the paper's aircraft; at 1 % it trims).
DIFFERENCE_STEP = 1e-2


@dataclass
class OptimizationResult:
    """What the optimizer found, in edge units.

    ``kinematics`` holds the six kinematics keys (free and fixed) at the
    result; ``results`` the cycle results there (the keys of ``evaluate``,
    plus ``body_drag_n`` and ``thrust_to_drag``); ``constraints`` each
    constraint's scaled slack (>= 0 when met); ``active_bounds`` the free
    variables at a bound; ``active_constraints`` those with no slack left.
    On failure the result is the best point found (feasible if any was, else
    the least infeasible) and ``message`` says which constraint failed and by
    how much.
    """

    success: bool
    message: str
    objective: str
    kinematics: dict[str, float]
    results: dict[str, float]
    constraints: dict[str, float]
    active_bounds: dict[str, str]
    active_constraints: list[str]
    free_variables: list[str]
    evaluations: int
    iterations: int
    starts: int

    def to_json(self) -> dict:
        """The object of ``orni-aero optimize --json``."""
        out = {"success": self.success, "message": self.message,
               "objective": self.objective, "kinematics": self.kinematics}
        out.update(self.results)
        out.update({"constraints": self.constraints, "active_bounds": self.active_bounds,
                    "active_constraints": self.active_constraints,
                    "free_variables": self.free_variables,
                    "evaluations": self.evaluations, "iterations": self.iterations,
                    "starts": self.starts})
        return out


class KinematicProblem:
    """The optimization problem of one configuration, on scaled variables."""

    def __init__(self, cfg: Config):
        opt = cfg.optimizer
        self.cfg = cfg
        self.model = model_from_config(cfg)
        self.n_time_steps = cfg.model.n_time_steps
        self.objective = opt.objective
        self.free = [name for name in DESIGN_VARIABLES if name in opt.free_variables]
        if not self.free:
            raise ValueError("optimizer.free_variables: nothing to optimize (empty list)")
        self.lower = np.array([opt[f"{name}_bounds"][0] for name in self.free])
        self.upper = np.array([opt[f"{name}_bounds"][1] for name in self.free])
        self.fixed = {name: cfg.kinematics[name] for name in DESIGN_VARIABLES}
        # The stroke's shape (mean, harmonics) stays as configured.
        self.stroke = stroke_from_config(cfg)
        if "flap_amplitude_deg" in self.free:
            high = opt.flap_amplitude_deg_bounds[1]
            reach = stroke_reach_deg(cfg.kinematics, high)
            if cfg.kinematics.flap_harmonics and reach >= 90.0:
                raise ValueError(
                    f"optimizer.flap_amplitude_deg_bounds: up to {high:g} deg, the stroke "
                    f"with kinematics.flap_harmonics reaches {reach:.1f} deg; expected an "
                    "upper bound that keeps it within +-90 deg")
        self.weight_n = self.model.weight_n
        self.min_lift_to_weight = opt.min_lift_to_weight
        self.margin = opt.efficiency_margin
        self.constraint_names = ["lift"]
        if opt.efficiency_constraint or self.objective == "max_efficiency":
            self.constraint_names += ["efficiency_low", "efficiency_high"]
        if self.objective in ("min_power", "max_efficiency"):
            self.constraint_names.append("thrust")
        self._cache: dict[bytes, tuple[np.ndarray, CycleResult]] = {}
        self.evaluations = 0
        # The least infeasible and the best feasible point seen, for the report.
        self.best_feasible: tuple[float, np.ndarray] | None = None
        self.least_infeasible: tuple[float, np.ndarray] | None = None

    # -- variables ---------------------------------------------------------

    def scale(self, values: dict[str, float]) -> np.ndarray:
        x = np.array([values[name] for name in self.free])
        return np.clip((x - self.lower) / (self.upper - self.lower), 0.0, 1.0)

    def kinematics_at(self, z: np.ndarray) -> dict[str, float]:
        values = dict(self.fixed)
        x = self.lower + np.clip(z, 0.0, 1.0) * (self.upper - self.lower)
        values.update(zip(self.free, (float(v) for v in x), strict=True))
        return values

    def initial_point(self) -> np.ndarray:
        opt = self.cfg.optimizer
        return self.scale({name: opt[f"{name}_initial"] for name in self.free})

    # -- one evaluation per design point -------------------------------------

    def evaluate(self, z: np.ndarray) -> tuple[np.ndarray, CycleResult]:
        """[objective, constraints...] at scaled point z, and the cycle."""
        key = np.asarray(z, dtype=float).tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        values = self.kinematics_at(z)
        result = self.model.cycle(kinematics_from_values(values, **self.stroke),
                                  self.n_time_steps)
        vector = self._objective_and_constraints(result, values["airspeed_m_s"])
        self.evaluations += 1
        self._track(np.array(z, dtype=float), vector)
        if len(self._cache) > 4096:  # an optimization revisits only recent points
            self._cache.clear()
        self._cache[key] = (vector, result)
        return vector, result

    def _objective_and_constraints(self, result: CycleResult, airspeed: float) -> np.ndarray:
        W = self.weight_n
        thrust_power, power = result.thrust * airspeed, result.power_aero
        if self.objective == "max_thrust":
            objective = -result.thrust / W
        elif self.objective == "min_power":
            objective = result.power_mech / W  # W per N: m/s
        else:
            objective = -(thrust_power / power if power > 0 else 0.0)
        constraints = []
        for name in self.constraint_names:
            if name == "lift":
                constraints.append(result.lift / W - self.min_lift_to_weight)
            elif name == "efficiency_low":
                constraints.append((thrust_power - self.margin * power) / (W * airspeed))
            elif name == "efficiency_high":
                constraints.append(((1 - self.margin) * power - thrust_power) / (W * airspeed))
            else:  # thrust
                constraints.append((result.thrust - body_drag(self.cfg, airspeed)) / W)
        return np.array([objective, *constraints])

    def _track(self, z: np.ndarray, vector: np.ndarray) -> None:
        violation = float(np.sum(np.maximum(-vector[1:], 0.0)))
        if violation <= FEASIBILITY_TOLERANCE:
            if self.best_feasible is None or vector[0] < self.best_feasible[0]:
                self.best_feasible = (float(vector[0]), z)
        elif self.least_infeasible is None or violation < self.least_infeasible[0]:
            self.least_infeasible = (violation, z)

    def absorb(self, outcome: StartOutcome) -> None:
        """Take a start's points and cost as if evaluated here, after what
        was (the first of equal objectives or violations is kept)."""
        self.evaluations += outcome.evaluations
        if outcome.best_feasible is not None and (
                self.best_feasible is None or outcome.best_feasible[0] < self.best_feasible[0]):
            self.best_feasible = outcome.best_feasible
        if outcome.least_infeasible is not None and (
                self.least_infeasible is None
                or outcome.least_infeasible[0] < self.least_infeasible[0]):
            self.least_infeasible = outcome.least_infeasible

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """Forward differences of [objective, constraints...], one evaluation
        per free variable (backward at an upper bound)."""
        base, _ = self.evaluate(z)
        jac = np.empty((base.size, z.size))
        for i in range(z.size):
            step = DIFFERENCE_STEP if z[i] + DIFFERENCE_STEP <= 1.0 else -DIFFERENCE_STEP
            shifted = z.copy()
            shifted[i] += step
            jac[:, i] = (self.evaluate(shifted)[0] - base) / step
        return jac

    # -- scipy callbacks --------------------------------------------------------

    def objective_value(self, z):
        return self.evaluate(z)[0][0]

    def objective_gradient(self, z):
        return self.jacobian(z)[0]

    def constraint_values(self, z):
        return self.evaluate(z)[0][1:]

    def constraint_jacobian(self, z):
        return self.jacobian(z)[1:]


def optimize(cfg: Config, map_starts=None) -> OptimizationResult:
    """Run the optimization the configuration describes.

    ``map_starts(function, cfgs, starts)`` runs ``function(cfg, start)`` on
    each start and returns the outcomes in order (default: here, one after another; a Dask
    client's map in ``replay.fleet.optimize_on``). Each start is one SLSQP
    run on a problem of its own, so the answer does not depend on where or in
    which order they ran."""
    problem = KinematicProblem(cfg)
    opt = cfg.optimizer
    starts = [problem.initial_point()]
    if opt.multistart > 0:
        sampler = qmc.LatinHypercube(d=len(problem.free), seed=opt.seed)
        starts += list(sampler.random(opt.multistart))
    starts.append(feasibility_scan(problem, opt.seed))
    if map_starts is None:
        outcomes = [run_start(cfg, z0) for z0 in starts]
    else:
        outcomes = list(map_starts(run_start, [cfg] * len(starts), starts))
    for outcome in outcomes:  # in start order, as if run here one after another
        problem.absorb(outcome)
    n_converged = sum(outcome.converged for outcome in outcomes)
    iterations = sum(outcome.iterations for outcome in outcomes)
    # The answer is the best feasible point evaluated anywhere (an iterate, a
    # difference point or an end point are all real designs), else the least
    # infeasible one, for the failure report.
    if problem.best_feasible is not None:
        z, feasible = problem.best_feasible[1], True
        message = (f"optimum: the best feasible point of {len(starts)} start(s); SLSQP "
                   f"converged in {n_converged}")
        if n_converged == 0:
            message += " (iteration limit): more iterations or starts may improve it"
    else:
        z, feasible = problem.least_infeasible[1], False
        message = "SLSQP: " + "; ".join(sorted({outcome.message for outcome in outcomes}))
    return _report(problem, z, feasible, message, iterations, starts)


@dataclass
class StartOutcome:
    """What one SLSQP start found: its best feasible and least infeasible
    points (``KinematicProblem``'s, None where none), its cost and how SLSQP
    said it ended."""

    best_feasible: tuple[float, np.ndarray] | None
    least_infeasible: tuple[float, np.ndarray] | None
    evaluations: int
    iterations: int
    converged: bool
    message: str


def run_start(cfg: Config, z0: np.ndarray) -> StartOutcome:
    """One SLSQP run of the configuration's problem from scaled point ``z0``."""
    problem = KinematicProblem(cfg)
    opt = cfg.optimizer
    constraints = [{"type": "ineq", "fun": problem.constraint_values,
                    "jac": problem.constraint_jacobian}]
    run = minimize(problem.objective_value, z0, jac=problem.objective_gradient,
                   method="SLSQP", bounds=[(0.0, 1.0)] * len(problem.free),
                   constraints=constraints,
                   options={"ftol": opt.tolerance, "maxiter": opt.max_iterations})
    problem.evaluate(np.clip(run.x, 0.0, 1.0))  # the end point is a candidate too
    return StartOutcome(problem.best_feasible, problem.least_infeasible, problem.evaluations,
                        int(run.nit), bool(run.success), str(run.message))


#: Points of the feasibility scan: one cycle evaluation each.
SCAN_POINTS = 64


def feasibility_scan(problem: KinematicProblem, seed: int) -> np.ndarray:
    """One more start, found without SLSQP: the best feasible point of a Latin
    hypercube over the bounds, else its least infeasible one.

    SLSQP's line search on this step-wise problem (the stall switch) differs
    between scipy builds: 1.11 fails to trim the paper's aircraft at 9 m/s
    from the starts where 1.17 trims it. A start inside the feasible set,
    found by evaluating the model alone, makes the answer depend on the model
    rather than on the build."""
    sampler = qmc.LatinHypercube(d=len(problem.free), seed=seed + 1)
    best, best_key = None, None
    for z in sampler.random(SCAN_POINTS):
        vector, _ = problem.evaluate(z)
        violation = float(np.sum(np.maximum(-vector[1:], 0.0)))
        key = (violation > FEASIBILITY_TOLERANCE, violation, vector[0])
        if best_key is None or key < best_key:
            best, best_key = z, key
    return best


def _report(problem: KinematicProblem, z: np.ndarray, feasible: bool, message: str,
            iterations: int, starts: list[np.ndarray]) -> OptimizationResult:
    vector, result = problem.evaluate(z)
    values = problem.kinematics_at(z)
    airspeed = values["airspeed_m_s"]
    slack = dict(zip(problem.constraint_names, (float(v) for v in vector[1:]), strict=True))
    active_bounds = {}
    for name, zi in zip(problem.free, z, strict=True):
        if zi <= ACTIVE_BOUND_TOLERANCE:
            active_bounds[name] = "lower"
        elif zi >= 1.0 - ACTIVE_BOUND_TOLERANCE:
            active_bounds[name] = "upper"
    active = [name for name, g in slack.items() if abs(g) <= ACTIVE_CONSTRAINT_TOLERANCE]
    success = feasible
    if not feasible:
        failed = [name for name, g in slack.items() if g < -FEASIBILITY_TOLERANCE]
        message = ("no feasible point; at the least infeasible point found: "
                   + "; ".join(_violation(problem, name, slack[name], result, airspeed)
                               for name in failed)
                   + "; met there: " + (", ".join(n for n in slack if n not in failed)
                                        or "nothing") + f" ({message}, {iterations} "
                   "iterations)")
    return OptimizationResult(
        success=success, message=message, objective=problem.objective,
        kinematics=values, results=performance(problem.cfg, result, airspeed,
                                               kinematics_from_values(values).axis_incidence),
        constraints=slack, active_bounds=active_bounds, active_constraints=active,
        free_variables=list(problem.free), evaluations=problem.evaluations,
        iterations=iterations, starts=len(starts))


def _violation(problem: KinematicProblem, name: str, slack: float, result: CycleResult,
               airspeed: float) -> str:
    """One failed constraint in its own terms."""
    if name == "lift":
        return (f"lift >= {problem.min_lift_to_weight:g} x weight fails: L/W = "
                f"{result.lift_to_weight:.3f}, short by {-slack:.3f}")
    if name == "thrust":
        drag = body_drag(problem.cfg, airspeed)
        return (f"thrust >= body drag fails: T = {result.thrust:.4g} N < "
                f"D = {drag:.4g} N, short by {drag - result.thrust:.4g} N")
    return (f"0 < efficiency < 1 fails: eta = {result.efficiency:.3g} (P_aero = "
            f"{result.power_aero:.4g} W)")


def power_required(cfg: Config, airspeeds) -> list[OptimizationResult]:
    """The minimum-power trim (objective ``min_power``, airspeed fixed) at each
    airspeed, by continuation: each speed starts from its neighbour's trim
    (multi-start only where no neighbour trimmed, or that start fails), in a
    forward pass and a backward pass, keeping the trim that needs less power."""
    free = [v for v in cfg.optimizer.free_variables if v != "airspeed_m_s"]
    base = cfg.with_values({"optimizer.objective": "min_power",
                            "optimizer.free_variables": free})
    speeds = [float(u) for u in airspeeds]
    trims: list[OptimizationResult | None] = [None] * len(speeds)

    def solve(i: int, neighbour: OptimizationResult | None,
              cold_retry: bool = True) -> OptimizationResult:
        updates: dict = {"kinematics.airspeed_m_s": speeds[i]}
        if neighbour is not None and neighbour.success:
            updates["optimizer.multistart"] = 0
            for name in free:
                low, high = base.optimizer[f"{name}_bounds"]
                updates[f"optimizer.{name}_initial"] = min(max(neighbour.kinematics[name],
                                                               low), high)
            warm = optimize(base.with_values(updates))
            if warm.success or not cold_retry:
                return warm
            updates = {"kinematics.airspeed_m_s": speeds[i]}
        return optimize(base.with_values(updates))

    def better(new: OptimizationResult, old: OptimizationResult | None) -> bool:
        if old is None or (new.success and not old.success):
            return True
        return new.success and new.results["power_mech_w"] < old.results["power_mech_w"]

    for i in range(len(speeds)):
        trims[i] = solve(i, trims[i - 1] if i > 0 else None)
    for i in range(len(speeds) - 2, -1, -1):
        if trims[i + 1].success:
            candidate = solve(i, trims[i + 1], cold_retry=False)
            if better(candidate, trims[i]):
                trims[i] = candidate
    return trims
