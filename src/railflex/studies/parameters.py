"""The parameters a study varies: each element's stiffness k_e and inertia J_e.

A parameter is named ``k_<element>`` [N/m] or ``J_<element>`` [kg m^2] (``k_e1``, ``J_e3``).
``k1``/``J3`` (1-based element index), ``k``/``J`` (the whole family) and ``all`` are
accepted too. Under a spec without given inertias, "J_e" is the diagonal entry M_ee(q) of the
model's mass matrix, and varying it by a factor s means M -> D M D with
D = diag(1, ..., sqrt(s), ..., 1): the entry M_ee scales by s, its row and column by sqrt(s)
(so M stays symmetric positive definite and its correlation structure is kept). For a
diagonal M = diag(J) this is exactly J_e -> s J_e.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from railflex.compliance import ComplianceSpec
from railflex.exceptions import RailflexError

#: ``k``: stiffness k_e [N/m]; ``J``: inertia J_e [kg m^2].
FAMILIES = ("k", "J")
UNITS = {"k": "N/m", "J": "kg m^2"}
LABELS = {"k": "stiffness", "J": "inertia"}


@dataclass(frozen=True)
class Parameter:
    """One parameter: family ``k`` or ``J`` of element ``index`` (named ``element``)."""

    family: str
    index: int
    element: str

    @property
    def name(self) -> str:
        return f"{self.family}_{self.element}"

    @property
    def unit(self) -> str:
        return UNITS[self.family]


def all_parameters(spec: ComplianceSpec, families: tuple[str, ...] = FAMILIES) -> list[Parameter]:
    """Every k_e then every J_e of ``spec`` (family by family, elements in spec order)."""
    return [Parameter(f, i, name) for f in families for i, name in enumerate(spec.names)]


def parse_parameters(text: str | None, spec: ComplianceSpec) -> list[Parameter]:
    """Comma-separated names (``k_e1,J_e3``, ``k1``, ``J``, ``all``) into parameters.

    None or ``all`` gives every parameter. Raises :class:`RailflexError` listing the valid names.
    """
    every = all_parameters(spec)
    if text is None:
        return every
    by_name = {p.name: p for p in every}
    out: list[Parameter] = []
    for item in (t.strip() for t in text.split(",")):
        if item == "all":
            chosen = every
        elif item in FAMILIES:
            chosen = [p for p in every if p.family == item]
        elif item in by_name:
            chosen = [by_name[item]]
        else:
            match = re.fullmatch(r"([kJ])(\d+)", item)
            index = int(match.group(2)) - 1 if match else -1
            if not match or not 0 <= index < len(spec.names):
                raise RailflexError(
                    f"unknown parameter {item!r}; valid: all, k, J, {', '.join(by_name)} "
                    f"(or k1..k{len(spec.names)}, J1..J{len(spec.names)})"
                )
            chosen = [by_name[f"{match.group(1)}_{spec.names[index]}"]]
        out += [p for p in chosen if p not in out]
    if not out:
        raise RailflexError("no parameter given; valid: all, k, J or names such as k_e1")
    return out


def log_scales(low: float = 0.1, high: float = 10.0, points: int = 41) -> np.ndarray:
    """Log-spaced scale factors from ``low`` to ``high`` (both > 0, low < high), shape (points,)."""
    if not (np.isfinite(low) and np.isfinite(high)) or low <= 0 or low >= high:
        raise RailflexError(
            f"scale range {low:g}:{high:g} must be finite with 0 < MIN < MAX, e.g. 0.1:10"
        )
    if isinstance(points, bool) or int(points) != points or points < 2:
        raise RailflexError(f"a sweep needs at least 2 points, got {points!r}")
    return np.geomspace(low, high, int(points))


def scaled_mass(mass: np.ndarray, index: int, scale: np.ndarray | float) -> np.ndarray:
    """D M D with D = diag(1, ..., sqrt(scale), ..., 1) at ``index``: M_ee -> scale M_ee.

    Args:
        mass: Mass matrix, shape (n, n) [kg m^2].
        scale: Factor(s) > 0, scalar or shape (T,); the result is (n, n) or (T, n, n).
    """
    scale = np.asarray(scale, dtype=float)
    d = np.ones((*scale.shape, mass.shape[-1]))
    d[..., index] = np.sqrt(scale)
    return d[..., :, None] * mass * d[..., None, :]


def inertia_direction(mass: np.ndarray, index: int) -> np.ndarray:
    """d M / d J_e of :func:`scaled_mass` at scale 1, per unit of M_ee, shape (n, n) [1]:
    (E_e M + M E_e) / (2 M_ee), E_e = e_e e_e^T (E_e itself for a diagonal M)."""
    out = np.zeros_like(mass)
    out[index, :] += mass[index, :]
    out[:, index] += mass[:, index]
    return out / (2 * mass[index, index])
