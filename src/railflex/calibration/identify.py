"""Identify the chosen compliances from measured tool displacements under known loads.

The problem is linear in the parameters x (:mod:`.observation`): A x = b, b the measured
displacements minus those of the elements no parameter holds. The fit:

- weights 1/sigma_m per row (equal weights without ``sigma_m``);
- identifiability from the SVD of the weighted, column-scaled (unit-norm columns) A: singular
  values below :data:`RANK_RTOL` times the largest are zero; a parameter whose unit vector
  has a component above :data:`NULL_SPACE_TOL` in the null space (a zero column, or a group of
  collinear ones) is named unidentifiable and kept at its nominal value, and the SVD is
  repeated on the rest until it has full rank;
- x >= 0 by bounded least squares (``scipy.optimize.lsq_linear``, method ``bvls``);
- optionally (``refine``) ``scipy.optimize.least_squares`` from that solution on the exact
  model (full forward kinematics of the augmented model, gravity included: the first-order
  model leaves out terms of relative size deflection / link length);
- covariance sigma^2 (A^T W A)^-1 over the identified parameters, with sigma = 1 when the file
  gives ``sigma_m`` (normal 95 % intervals, +-1.96 std) and sigma^2 = |W^(1/2) r|^2 / (3N - P)
  otherwise (Student-t intervals with 3N - P degrees of freedom); a stiffness's interval is
  the compliance's mapped through k = 1/c (unbounded above when it reaches c <= 0);
- RMS residual sqrt(mean_i |r_i|^2) over rows [m] with the nominal model (before) and the
  fitted one (after), the explained fraction 1 - |r_after|^2 / |d|^2 (d all measured
  displacements), and the k-fold cross-validated RMS of the linear fit (rows shuffled by a
  seeded generator, each fold predicted by a fit to the others).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from railflex.calibration.measurements import Measurements, MeasurementsError
from railflex.calibration.observation import ExactDisplacement, stacked_observations
from railflex.calibration.parameters import Parameter
from railflex.compliance.elastic_model import ElasticModel

#: Singular values of the scaled observation matrix below this fraction of the largest are zero.
RANK_RTOL = 1e-8
#: A parameter whose unit vector reaches this far into the null space is unidentifiable.
NULL_SPACE_TOL = 1e-3
#: Rows whose scaled observations are below this fraction of the largest row's have no effect.
ROW_RTOL = 1e-12
#: A fitted x at most this fraction of its nominal is at the bound x >= 0 (rigid).
AT_BOUND_RTOL = 1e-9
#: Number of largest residual rows reported.
LARGEST = 5


@dataclass(frozen=True)
class LinearProblem:
    """The stacked linear problem of a measurements set.

    Attributes:
        parameters: The chosen parameters (P).
        matrix: A, shape (3N, P) [m per unit x].
        fixed_m: Displacement of the elements no parameter holds, shape (3N,) [m].
        weights: 1 / sigma per equation, shape (3N,) [1/m] (ones without sigma_m).
        sigma_given: True when the file gives sigma_m.
    """

    parameters: list[Parameter]
    matrix: np.ndarray
    fixed_m: np.ndarray
    weights: np.ndarray
    sigma_given: bool

    @property
    def rows(self) -> int:
        return self.matrix.shape[0] // 3

    @property
    def nominal_x(self) -> np.ndarray:
        return np.array([p.nominal_x for p in self.parameters])


def linear_problem(
    elastic: ElasticModel, measurements: Measurements, parameters: list[Parameter]
) -> LinearProblem:
    """Build A and check it against the data (see :func:`identify` for the errors)."""
    where = measurements.path
    n_params = len(parameters)
    sigma_given = measurements.sigma_m is not None
    equations = 3 * measurements.count
    needed = n_params if sigma_given else n_params + 1
    if equations < needed:
        raise MeasurementsError(
            f"{where}: {measurements.count} rows give {equations} equations, fewer than the "
            f"{needed} needed for {n_params} parameters"
            + ("" if sigma_given else " and sigma (no sigma_m column)")
            + "; measure more poses or choose fewer --params"
        )
    loads = measurements.wrench if measurements.has_moment else measurements.wrench[:, :3]
    matrix, fixed = stacked_observations(elastic, measurements.positions, loads, parameters)
    sigma = measurements.sigma_m
    weights = np.ones(equations) if sigma is None else np.repeat(1.0 / sigma, 3)
    scaled = matrix * np.array([p.nominal_x for p in parameters])
    per_row = np.linalg.norm(scaled.reshape(measurements.count, 3 * n_params), axis=1)
    dead = np.flatnonzero(per_row <= ROW_RTOL * max(float(per_row.max()), 1e-300))
    if dead.size:
        names = ", ".join(p.name for p in parameters)
        raise MeasurementsError(
            f"{where}: row {dead[0] + 1}: its wrench has no effect on any chosen parameter "
            f"({names}) at that pose; drop the row or change its load"
        )
    return LinearProblem(parameters, matrix, fixed, weights, sigma_given)


def identifiable_columns(matrix: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, int]:
    """(mask (P,) of the identifiable parameters, rank of the scaled matrix) of A (3N, P)."""
    weighted = matrix * weights[:, None]
    norms = np.linalg.norm(weighted, axis=0)
    keep = norms > ROW_RTOL * max(float(norms.max(initial=0.0)), 1e-300)
    rank = None
    while keep.any():
        idx = np.flatnonzero(keep)
        s, vt = np.linalg.svd(weighted[:, idx] / norms[idx], full_matrices=False)[1:]
        r = int(np.sum(s > RANK_RTOL * s[0]))
        if rank is None:
            rank = r
        if r == idx.size:
            break
        reach = np.linalg.norm(vt[r:], axis=0)
        drop = reach > NULL_SPACE_TOL
        if not drop.any():  # the null space spread thinly: drop the column it reaches most
            drop = reach == reach.max()
        keep[idx[drop]] = False
    return keep, int(rank or 0)


def condition_number(matrix: np.ndarray, weights: np.ndarray) -> float:
    """Condition number of the weighted A (3N, P) with unit-norm columns (inf when singular)."""
    weighted = matrix * weights[:, None]
    norms = np.linalg.norm(weighted, axis=0)
    if weighted.shape[1] == 0 or np.any(norms == 0):
        return float(np.inf)
    s = np.linalg.svd(weighted / norms, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float(np.inf)


def bounded_fit(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """x >= 0 minimising |A x - rhs| (A (m, p) already weighted), columns scaled to unit norm."""
    norms = np.linalg.norm(matrix, axis=0)
    result = optimize.lsq_linear(matrix / norms, rhs, bounds=(0, np.inf), method="bvls")
    return np.asarray(result.x / norms)


@dataclass(frozen=True)
class Fit:
    """One fit of a :class:`LinearProblem`.

    Attributes:
        x: Fitted x (nominal where unidentifiable), shape (P,).
        std_x: Standard error of x, shape (P,) (NaN where unidentifiable).
        ci_x: 95 % interval of x, shape (P, 2) (NaN where unidentifiable).
        identifiable: Mask, shape (P,).
        rank: Rank of the scaled observation matrix of all P parameters.
        condition_number: Of the scaled observation matrix of the identified parameters.
        sigma_m: sigma [m]: 1 per unit weight when given per row, else the estimate.
        residual_m: Rows' residual vectors with the fitted model, shape (N, 3) [m].
        cv_rms_m: k-fold cross-validated RMS [m] (NaN with no folds).
        weighted_rss: |W^(1/2) r|^2 [1 with sigma_m, else m^2].
    """

    x: np.ndarray
    std_x: np.ndarray
    ci_x: np.ndarray
    identifiable: np.ndarray
    rank: int
    condition_number: float
    sigma_m: float
    residual_m: np.ndarray
    cv_rms_m: float
    weighted_rss: float


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify` (SI units; x as in :class:`Parameter`).

    Attributes:
        source: The measurements file.
        parameters: The chosen parameters (P).
        fit: The fit (x, its standard errors and intervals, identifiability, residuals).
        sigma_given: True when the file gives sigma_m (normal intervals), else Student-t.
        dof: 3N - P_identified.
        residual_before_m: Rows' residual vectors with the nominal model, shape (N, 3) [m].
        measured_m: The measured displacements, shape (N, 3) [m].
        folds: k of the cross-validation.
        refined: True when the exact-model refinement ran.
        linearisation_gap_m: RMS over rows of the exact model's displacement minus the
            first-order one at the fitted x [m]: when it is not small against the residual,
            the first-order fit is biased and ``refine`` is needed.
    """

    source: str
    parameters: list[Parameter]
    fit: Fit
    sigma_given: bool
    dof: int
    residual_before_m: np.ndarray
    measured_m: np.ndarray
    folds: int
    refined: bool
    linearisation_gap_m: float

    @property
    def x(self) -> np.ndarray:
        """Fitted x (nominal where unidentifiable), shape (P,)."""
        return self.fit.x

    @property
    def std_x(self) -> np.ndarray:
        """Standard error of x, shape (P,) (NaN where unidentifiable)."""
        return self.fit.std_x

    @property
    def ci_x(self) -> np.ndarray:
        """95 % interval of x, shape (P, 2) (NaN where unidentifiable)."""
        return self.fit.ci_x

    @property
    def identifiable(self) -> np.ndarray:
        return self.fit.identifiable

    @property
    def rank(self) -> int:
        """Rank of the scaled observation matrix of all P parameters."""
        return self.fit.rank

    @property
    def condition_number(self) -> float:
        """Of the scaled observation matrix of the identified parameters [1]."""
        return self.fit.condition_number

    @property
    def sigma_m(self) -> float:
        """sigma [m]: 1 per unit weight when given per row, else the estimate."""
        return self.fit.sigma_m

    @property
    def residual_after_m(self) -> np.ndarray:
        """Rows' residual vectors with the fitted model, shape (N, 3) [m]."""
        return self.fit.residual_m

    @property
    def cv_rms_m(self) -> float:
        """k-fold cross-validated RMS [m] (NaN with no folds)."""
        return self.fit.cv_rms_m

    @property
    def rms_before_m(self) -> float:
        return _rms(self.residual_before_m)

    @property
    def rms_after_m(self) -> float:
        return _rms(self.residual_after_m)

    @property
    def explained_fraction(self) -> float:
        """1 - |r_after|^2 / |d|^2 [1]."""
        return float(1 - np.sum(self.residual_after_m**2) / np.sum(self.measured_m**2))

    @property
    def removed_fraction(self) -> float:
        """1 - |r_after|^2 / |r_before|^2 [1]: the share of the nominal model's misfit removed."""
        before = float(np.sum(self.residual_before_m**2))
        return float(1 - np.sum(self.residual_after_m**2) / before) if before > 0 else 0.0

    @property
    def chi2_per_dof(self) -> float | None:
        """|W^(1/2) r|^2 / (3N - P) [1] with the given sigma_m (about 1 when the model and the
        sigma hold; much larger: the intervals are too narrow), None without sigma_m."""
        if not self.sigma_given:
            return None
        return self.fit.weighted_rss / self.dof if self.dof > 0 else None

    @property
    def unidentifiable(self) -> list[str]:
        return [p.name for p, ok in zip(self.parameters, self.identifiable, strict=True) if not ok]

    @property
    def interval(self) -> str:
        return "normal" if self.sigma_given else "student-t"

    def largest_residuals(self, count: int = LARGEST) -> list[tuple[int, float]]:
        """(row from 1, |r_after| [m]) of the largest residuals, largest first."""
        norms = np.linalg.norm(self.residual_after_m, axis=1)
        order = np.argsort(-norms, kind="stable")[:count]
        return [(int(i) + 1, float(norms[i])) for i in order]

    def parameter_rows(self) -> list[dict[str, Any]]:
        """Per parameter: name, element, nominal, value, std_error, ci95, unit, ... (JSON)."""
        out = []
        for i, p in enumerate(self.parameters):
            ok = bool(self.identifiable[i])
            row: dict[str, Any] = {
                "name": p.name,
                "element": p.name,
                "joint": p.joint,
                "group": p.group,
                "quantity": p.quantity,
                "members": len(p.members),
                "nominal": p.nominal,
                "value": _finite_or_none(p.value(self.x[i])) if ok else p.nominal,
                "std_error": _finite_or_none(p.value_std(self.x[i], self.std_x[i])) if ok else None,
                "ci95": _interval(p, self.ci_x[i]) if ok else None,
                "unit": p.unit,
                "identifiable": ok,
                "at_bound": bool(ok and self.x[i] <= AT_BOUND_RTOL * p.nominal_x),
            }
            out.append(row)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "measurements": self.source,
            "parameters": self.parameter_rows(),
            "rms_before_m": self.rms_before_m,
            "rms_after_m": self.rms_after_m,
            "cv_rms_m": _finite_or_none(self.cv_rms_m),
            "cv_folds": self.folds,
            "explained_fraction": self.explained_fraction,
            "removed_fraction": self.removed_fraction,
            "chi2_per_dof": self.chi2_per_dof,
            "condition_number": _finite_or_none(self.condition_number),
            "rank": self.rank,
            "unidentifiable": self.unidentifiable,
            "rows": int(self.measured_m.shape[0]),
            "largest_residuals": [{"row": r, "residual_m": v} for r, v in self.largest_residuals()],
            "sigma_m": None if self.sigma_given else self.sigma_m,  # estimated only
            "sigma_source": "sigma_m column" if self.sigma_given else "residuals",
            "interval": self.interval,
            "dof": self.dof,
            "refined": self.refined,
            "linearisation_gap_m": self.linearisation_gap_m,
        }


def _rms(residual: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _interval(p: Parameter, ci: np.ndarray) -> list[float | None]:
    """The interval of x mapped to the reported value (a stiffness: k = 1/c, reversed)."""
    if p.kind == "factor":
        return [float(ci[0]), float(ci[1])]
    low, high = p.value(ci[1]), p.value(ci[0])
    return [_finite_or_none(low), _finite_or_none(high)]


def fit(
    problem: LinearProblem,
    measured_m: np.ndarray,
    folds: int = 5,
    seed: int = 0,
    exact: Any = None,
) -> Fit:
    """The linear (or, with ``exact``, a function x -> displacements (3N,) [m], the refined)
    fit of one set of measured displacements (N, 3) [m]."""
    a, w = problem.matrix, problem.weights
    nominal = problem.nominal_x
    keep, rank = identifiable_columns(a, w)
    b = measured_m.ravel() - problem.fixed_m
    rhs = b - a[:, ~keep] @ nominal[~keep]
    x = nominal.copy()
    x[keep] = bounded_fit(a[:, keep] * w[:, None], rhs * w)
    jac = a[:, keep]
    residual = b - a @ x
    if exact is not None:
        x, residual, jac = _refine(exact, x, keep, w, measured_m)
    wj = jac * w[:, None]
    dof = a.shape[0] - int(keep.sum())
    rss = float(np.sum((residual * w) ** 2))
    from scipy import stats  # here: importing scipy.stats takes most of a second

    if problem.sigma_given:
        sigma2, quantile = 1.0, float(stats.norm.ppf(0.975))
    else:
        sigma2 = rss / dof
        quantile = float(stats.t.ppf(0.975, dof))
    norms = np.linalg.norm(wj, axis=0)
    _, s, vt = np.linalg.svd(wj / norms, full_matrices=False)
    cov = (vt.T / s**2) @ vt / np.outer(norms, norms) * sigma2
    std = np.full(x.size, np.nan)
    std[keep] = np.sqrt(np.diag(cov))
    ci = np.full((x.size, 2), np.nan)
    ci[keep, 0] = x[keep] - quantile * std[keep]
    ci[keep, 1] = x[keep] + quantile * std[keep]
    condition = float(s[0] / s[-1]) if keep.any() else float(np.inf)
    cv = cross_validated_rms(problem, measured_m, keep, folds, seed, exact) if folds else np.nan
    return Fit(
        x, std, ci, keep, rank, condition, float(np.sqrt(sigma2)), residual.reshape(-1, 3), cv, rss
    )


def cross_validated_rms(
    problem: LinearProblem,
    measured_m: np.ndarray,
    keep: np.ndarray,
    folds: int,
    seed: int,
    exact: Any = None,
) -> float:
    """k-fold CV RMS [m]: rows split by a seeded permutation, each fold predicted by the
    bounded linear fit to the others (refined on the exact model when ``exact`` is given)."""
    n = problem.rows
    k = min(folds, n)
    order = np.random.default_rng(seed).permutation(n)
    a, w = problem.matrix, problem.weights
    nominal = problem.nominal_x
    b = measured_m.ravel() - problem.fixed_m
    total = 0.0
    for fold in np.array_split(order, k):
        test = np.zeros(n, dtype=bool)
        test[fold] = True
        eq = np.repeat(test, 3)
        x = nominal.copy()
        train = keep & identifiable_columns(a[~eq], w[~eq])[0]  # the others stay nominal
        x[train] = bounded_fit(
            a[~eq][:, train] * w[~eq, None],
            b[~eq] * w[~eq] - (a[~eq][:, ~train] @ nominal[~train]) * w[~eq],
        )
        if exact is None:
            total += float(np.sum((b[eq] - a[eq] @ x) ** 2))
        else:
            x = _refine(exact, x, train, w, measured_m, ~eq)[0]
            total += float(np.sum((measured_m.ravel()[eq] - exact(x)[eq]) ** 2))
    return float(np.sqrt(total / n))


def _refine(
    exact: Any,
    x0: np.ndarray,
    keep: np.ndarray,
    w: np.ndarray,
    measured: np.ndarray,
    equations: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """least_squares on the exact model from x0 (bounds x >= 0, variables scaled by x0) over
    ``equations`` (mask (3N,), default all): (x, residual (3N,) [m], d(displacement)/dx of the
    identified parameters (3N, P_id) from the solver's finite-difference Jacobian; rows outside
    ``equations`` are zero)."""
    scale = np.where(x0[keep] > 0, x0[keep], 1.0)
    eq = np.ones(w.size, dtype=bool) if equations is None else equations
    target = measured.ravel()

    def residual(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[keep] = z * scale
        return np.asarray(((target - exact(x)) * w)[eq])

    result = optimize.least_squares(
        residual, x0[keep] / scale, bounds=(0, np.inf), xtol=1e-15, ftol=1e-15, gtol=1e-15
    )
    x = x0.copy()
    x[keep] = result.x * scale
    jac = np.zeros((w.size, int(keep.sum())))
    jac[eq] = -np.asarray(result.jac) / w[eq, None] / scale
    return x, target - exact(x), jac


def identify(
    elastic: ElasticModel,
    measurements: Measurements,
    parameters: list[Parameter],
    refine: bool = False,
    folds: int = 5,
    seed: int = 0,
) -> Identification:
    """Identify ``parameters`` from ``measurements`` (see the module docstring).

    Weighted bounded least squares on the compliances (1/k [rad/(N m)] of a joint spring,
    [m/N] of a prismatic or bending/tensile element, a factor [-] on a multi-DOF row's
    compliance), then with ``refine`` a fit of the exact model; ``folds``-fold
    cross-validation seeded by ``seed``. The result reports stiffnesses [N m/rad, N/m],
    standard errors and 95 % intervals, and the RMS residuals [m].

    Raises:
        MeasurementsError: fewer equations than parameters (+1 for sigma without sigma_m), a
            row whose wrench has no effect on any chosen parameter (the row is named).
    """
    problem = linear_problem(elastic, measurements, parameters)
    measured = measurements.displacement_m

    loads = measurements.wrench if measurements.has_moment else measurements.wrench[:, :3]
    exact = ExactDisplacement(elastic, measurements.positions, loads, parameters)
    result = fit(problem, measured, folds, seed, exact if refine else None)
    nominal = problem.nominal_x
    first_order = problem.fixed_m + problem.matrix @ result.x
    gap = exact(result.x) - first_order
    if refine:
        before = measured - exact(nominal).reshape(-1, 3)
    else:
        before = (measured.ravel() - problem.fixed_m - problem.matrix @ nominal).reshape(-1, 3)
    return Identification(
        source=measurements.path,
        parameters=parameters,
        fit=result,
        sigma_given=problem.sigma_given,
        dof=int(3 * measurements.count - result.identifiable.sum()),
        residual_before_m=before,
        measured_m=measured,
        folds=min(folds, measurements.count),
        refined=refine,
        linearisation_gap_m=_rms(gap.reshape(-1, 3)),
    )
