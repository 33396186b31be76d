"""A Markdown report of the paper's claims (spec section 5) with its figures as PNG files.

For each setup (by default: method ``paper`` with the ``paper`` preset, and method ``modal``
with the ``physical`` preset) it runs the sweeps (Fig. 3), the influence coefficients (Fig. 4)
and the deviation sensitivities (Fig. 6) at the home configuration and over a seeded Sobol
workspace sample, checks every claim of :data:`railflex.studies.claims.CLAIMS` and writes
``report.md``, ``report.json`` and three PNGs per setup into one folder.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from railflex import __version__
from railflex.compliance import ElasticModel, preset
from railflex.exceptions import OutputError
from railflex.robot import Robot
from railflex.studies.claims import (
    CLAIMS,
    MEASURES,
    TIE_RTOL,
    Claim,
    SetupMeasures,
    rule_holds,
    setup_measures,
    verdict,
)
from railflex.studies.influence import Influence, WorkspaceInfluence, influence, workspace_influence
from railflex.studies.sensitivity import (
    DeviationSensitivity,
    deviation_sensitivity,
    workspace_sensitivity,
)
from railflex.studies.sweep import SweepResult, sweep, write_sweep_csv
from railflex.studies.tables import write_text
from railflex.studies.workspace import DEFAULT_SAMPLES, workspace_sample

REPORT_NAME = "report.md"


@dataclass(frozen=True)
class Setup:
    """A method and a compliance model to check the claims under."""

    label: str
    elastic: ElasticModel
    method: str

    @property
    def slug(self) -> str:
        return f"{self.method}_{self.elastic.spec.name}".replace(" ", "_").replace("/", "_")


#: (label, preset, method) of the default setups.
STANDARD_SETUPS = (
    ("paper method, paper preset", "paper", "paper"),
    ("modal method, physical preset", "physical", "modal"),
)


def standard_setups(robot: Robot) -> list[Setup]:
    """Method ``paper`` with the ``paper`` preset, method ``modal`` with ``physical``."""
    return [
        Setup(label, ElasticModel(robot, preset(name)), method)
        for label, name, method in STANDARD_SETUPS
    ]


@dataclass(frozen=True)
class SetupStudy:
    """Every study of one setup, its measures and the figures written."""

    setup: Setup
    sweep: SweepResult
    at_home: Influence
    over: WorkspaceInfluence
    sensitivity: DeviationSensitivity
    sensitivity_max: np.ndarray
    measures: SetupMeasures
    figures: dict[str, str] = field(default_factory=dict)

    def outcome(self, claim: Claim) -> tuple[bool, bool, str]:
        at_home, over = self.measures.check(claim)
        return at_home, over, verdict(at_home, over)


@dataclass(frozen=True)
class Report:
    """The report written: its path, the studies and one verdict per claim and setup."""

    path: Path
    studies: tuple[SetupStudy, ...]
    verdicts: dict[str, dict[str, str]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "report": str(self.path),
            "files": sorted(
                str(self.path.parent / f) for s in self.studies for f in s.figures.values()
            ),
            "setups": [s.setup.label for s in self.studies],
            "verdicts": self.verdicts,
        }


def study_setup(
    setup: Setup,
    samples: np.ndarray,
    out_dir: Path,
    positions: np.ndarray | None = None,
    progress: bool = False,
) -> SetupStudy:
    """Run the studies of one setup and write its figures and sweep CSV into ``out_dir``."""
    from railflex.studies.plots import plot_influence, plot_sensitivity, plot_sweep

    elastic, method = setup.elastic, setup.method
    swept = sweep(elastic, positions, method, progress=progress)
    at_home = influence(elastic, positions, method)
    over = workspace_influence(elastic, samples, method, at_home.parameters, progress=progress)
    sens = deviation_sensitivity(elastic, positions)
    sens_max = np.abs(workspace_sensitivity(elastic, samples)).max(axis=0)
    measures = setup_measures(setup.label, elastic, method, at_home, over, sens, sens_max)
    figures = {
        "sweep": f"{setup.slug}_sweep.png",
        "influence": f"{setup.slug}_influence.png",
        "sensitivity": f"{setup.slug}_sensitivity.png",
        "sweep_csv": f"{setup.slug}_sweep.csv",
    }
    plot_sweep(
        swept,
        out_dir / figures["sweep"],
        f"Fig. 3 — {setup.label}: tool error vs one parameter at home",
    )
    plot_influence(
        at_home,
        out_dir / figures["influence"],
        over,
        f"Fig. 4 — {setup.label}: influence coefficients at home",
    )
    plot_sensitivity(
        sens,
        out_dir / figures["sensitivity"],
        sens_max,
        f"Fig. 6 — {setup.label}: d e / d dtheta_e",
    )
    write_sweep_csv(swept, out_dir / figures["sweep_csv"])
    return SetupStudy(setup, swept, at_home, over, sens, sens_max, measures, figures)


def write_report(
    robot: Robot,
    out_dir: str | Path,
    setups: list[Setup] | None = None,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    positions: np.ndarray | None = None,
    progress: bool = False,
) -> Report:
    """Check every claim under each setup and write ``report.md`` and its files to ``out_dir``.

    Args:
        robot: The robot (the bundled rail arm for the standard setups).
        out_dir: Output folder, created if missing.
        setups: Default :func:`standard_setups`.
        samples: Size of the Sobol workspace sample.
        seed: Its seed.
        positions: The reference configuration (default home), shape (nv,).
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create {out}: {exc.strerror or exc}") from exc
    setups = standard_setups(robot) if setups is None else setups
    sample = workspace_sample(robot, samples, seed)
    studies = tuple(study_setup(s, sample, out, positions, progress) for s in setups)
    verdicts = {c.key: {s.setup.label: s.outcome(c)[2] for s in studies} for c in CLAIMS}
    home = studies[0].at_home.positions
    text = _markdown(robot, studies, samples, seed, home)
    path = out / REPORT_NAME
    data = {
        "railflex": __version__,
        "robot": robot.name,
        "q_home": home.tolist(),
        "samples": samples,
        "seed": seed,
        "claims": [
            {
                "key": c.key,
                "source": c.source,
                "statement": c.statement,
                "test": c.test,
                "measure": c.measure,
                "rule": c.rule,
                "targets": list(c.targets),
                "verdicts": verdicts[c.key],
            }
            for c in CLAIMS
        ],
        "setups": [s.measures.to_dict() for s in studies],
    }
    write_text(path, text)
    write_text(out / "report.json", json.dumps(data, indent=1, allow_nan=False))
    return Report(path, studies, verdicts)


# -- Markdown ---------------------------------------------------------------------------------
def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _vector(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in x) + "]"


def _ranked(values: np.ndarray, names: list[str], target: str) -> str:
    """``e7 = 1.2e-05 (rank 5 of 7)``; tied values (relative TIE_RTOL) share a rank."""
    value = values[names.index(target)]
    tol = TIE_RTOL * float(np.max(np.abs(values), initial=0.0))
    rank = 1 + int(np.sum(values > value + tol))
    tied = int(np.sum(np.abs(values - value) <= tol)) - 1
    note = f", tied with {tied} other{'s' if tied > 1 else ''}" if tied else ""
    return f"{target} = {_fmt(value)} (rank {rank} of {len(names)}{note})"


def _evidence(claim: Claim, values: np.ndarray, m: SetupMeasures) -> str:
    """The numbers a verdict rests on, in words."""
    names = m.elements
    if claim.rule == "bending_over_tensile":
        bend = [i for i, k in enumerate(m.kinds) if k == "bending"]
        tens = [i for i, k in enumerate(m.kinds) if k == "tensile"]
        lo = min(bend, key=lambda i: values[i])
        hi = max(tens, key=lambda i: values[i])
        return (
            f"smallest bending {names[lo]} = {_fmt(values[lo])}, largest tensile "
            f"{names[hi]} = {_fmt(values[hi])}"
        )
    parts = [_ranked(values, names, t) for t in claim.targets]
    order = np.argsort(-values, kind="stable")
    if claim.rule == "least":
        parts.append(f"the smallest is {names[order[-1]]} = {_fmt(values[order[-1]])}")
    else:
        top = ", ".join(f"{names[i]} = {_fmt(values[i])}" for i in order[: len(claim.targets)])
        parts.append(f"the largest: {top}")
    return "; ".join(parts)


def _markdown(
    robot: Robot, studies: tuple[SetupStudy, ...], samples: int, seed: int, home: np.ndarray
) -> str:
    lines = [
        "# railflex report: the paper's claims",
        "",
        f"Generated by railflex {__version__} for robot `{robot.name}` (tool frame "
        f'`{robot.tool_frame}`). Reference configuration ("home"): q = {_vector(home)} '
        f"({', '.join(robot.joint_names)}; rad, m for the rail). Workspace sample: {samples} "
        f"configurations of a scrambled Sobol sequence (scipy.stats.qmc, seed {seed}) over the "
        "joint limits. The tool error e = p(q + dtheta) - p(q) [m] is the position error that "
        "`railflex analyze` reports for the method; nothing below was tuned.",
        "",
        "## Setups",
        "",
        "| setup | method | compliance | inertia | |e| at home [µm] | max |e| over the sample "
        "[µm] | |e| over every sweep 0.1x..10x [µm] |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in studies:
        spec = s.setup.elastic.spec
        inertia = "given J_e, M = diag(J)" if spec.has_given_inertia else "M(q) from the model"
        norms = np.concatenate([w.norm_m for w in s.sweep.sweeps]) * 1e6
        lines.append(
            f"| {s.setup.label} | {s.setup.method} | {spec.name} | {inertia} | "
            f"{np.linalg.norm(s.at_home.error_m) * 1e6:.4g} | "
            f"{np.linalg.norm(s.over.error_m, axis=-1).max() * 1e6:.4g} | "
            f"{norms.min():.4g} .. {norms.max():.4g} |"
        )
    lines += [
        "",
        "Initial conditions: each element's tip displacement 0.1 mm and velocity 5 mm/s as in "
        "the paper (dtheta_e0 = d / L_e, dthetadot_e0 = v / L_e), unless the spec says otherwise.",
        "",
        "## How each claim is tested",
        "",
        "Every derivative is analytic (chain rule through the natural frequencies, the modes "
        "and the elastic Jacobian at the deflected configuration) and checked against finite "
        "differences by the test suite. Measures, one value per element:",
        "",
        "- `elasticity_k`, `elasticity_J`: |d ln|e| / d ln k_e| and |d ln|e| / d ln J_e| [1], the "
        "relative change of the error norm per relative change of the parameter. This is the "
        'test of "influence on the error" (Fig. 3): dimensionless, so a stiff element and a '
        "soft one compare fairly.",
        "- `coefficient_k`, `coefficient_J`: the Euclidean norm of the influence coefficient "
        "Y = d e / d beta (paper eq. 22) in SI units, m/(N/m) and m/(kg m^2) (Fig. 4). These "
        "depend on the units and on the magnitude of each k_e and J_e, as the paper's do.",
        "- `sensitivity_x`, `_y`, `_z`: |d e_a / d dtheta_e| [m/rad], the linear rows of the "
        "elastic Jacobian at dtheta = 0 (Fig. 6).",
        "",
        "Each measure is taken at home and as the maximum over the workspace sample. A claim "
        "**agrees** under a setup when its test holds at home and over the sample, **partly** "
        "when it holds for only one of them, and **does not agree** otherwise. Values within "
        'a relative 1e-9 of each other count as tied, and a tie satisfies "greatest"/"least"; '
        "a measure that is zero for every element supports no claim.",
        "",
        "Under a model mass matrix M(q), J_e means the diagonal entry M_ee(q), varied by "
        "M -> D M D with D = diag(1, .., sqrt(s), .., 1) (M_ee scales by s, its row and column by "
        "sqrt(s)); for a diagonal M this is J_e -> s J_e.",
        "",
        "## Verdicts",
        "",
        "| claim | source | test | " + " | ".join(s.setup.label for s in studies) + " |",
        "|---|---|---|" + "---|" * len(studies),
    ]
    for c in CLAIMS:
        cells = " | ".join(f"**{s.outcome(c)[2]}**" for s in studies)
        lines.append(f"| {c.statement} | {c.source} | {c.test} | {cells} |")
    lines += ["", "## Evidence", ""]
    for number, c in enumerate(CLAIMS, 1):
        lines += [f"### {number}. {c.statement} ({c.source})", "", f"Test: {c.test}.", ""]
        for s in studies:
            at_home, over, word = s.outcome(c)
            m = s.measures
            lines.append(
                f"- {s.setup.label}: **{word}**. At home ({'holds' if at_home else 'fails'}): "
                f"{_evidence(c, m.home[c.measure], m)}. Max over the sample "
                f"({'holds' if over else 'fails'}): {_evidence(c, m.workspace[c.measure], m)}."
            )
        lines.append("")
    lines += _observations(studies)
    lines += ["## Measures", ""]
    for key, (label, unit) in MEASURES.items():
        lines += [f"### `{key}`: {label} [{unit}]", ""]
        header = ["element", "kind"]
        for s in studies:
            header += [f"{s.setup.label}: home", f"{s.setup.label}: max over sample"]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        m0 = studies[0].measures
        for i, name in enumerate(m0.elements):
            row = [name, m0.kinds[i]]
            for s in studies:
                row += [_fmt(s.measures.home[key][i]), _fmt(s.measures.workspace[key][i])]
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    lines += ["## Figures", ""]
    for s in studies:
        f = s.figures
        lines += [
            f"### {s.setup.label}",
            "",
            f"Sweeps at home (data: [{f['sweep_csv']}]({f['sweep_csv']})):",
            "",
            f"![Fig. 3, {s.setup.label}]({f['sweep']})",
            "",
            f"![Fig. 4, {s.setup.label}]({f['influence']})",
            "",
            f"![Fig. 6, {s.setup.label}]({f['sensitivity']})",
            "",
        ]
    return "\n".join(lines)


def _observations(studies: tuple[SetupStudy, ...]) -> list[str]:
    """Facts the numbers show that bear on how to read the claims (only those that hold)."""
    lines: list[str] = []
    for s in studies:
        m = s.measures
        ek, ej = m.home["elasticity_k"], m.home["elasticity_J"]
        wk, wj = m.workspace["elasticity_k"], m.workspace["elasticity_J"]
        if (
            s.setup.method == "paper"
            and np.allclose(ek, ej, rtol=1e-6, atol=0)
            and np.allclose(wk, wj, rtol=1e-6, atol=0)
        ):
            lines.append(
                f"- {s.setup.label}: |d ln|e|/d ln k_e| = |d ln|e|/d ln J_e| for every element, "
                "at home and over the sample (omega_e depends on k_e / J_e only), so under this "
                'method "k7 greatest" and "J7 least" cannot both hold.'
            )
        largest = max(float(wk.max()), float(wj.max()))
        if largest < 1e-2:
            lines.append(
                f"- {s.setup.label}: the error is nearly insensitive to every k_e and J_e (largest "
                f"elasticity over the sample {largest:.3g}): with the paper's initial conditions "
                "the prescribed initial displacement dominates the deviation "
                "sqrt(dtheta0^2 + (dthetadot0/omega)^2), so the rankings rest on small differences."
            )
    if not lines:
        return []
    return ["## Observations", "", *lines, ""]


def verdicts_from_markdown(text: str) -> dict[str, dict[str, str]]:
    """Recompute every verdict from the numbers printed in the report's measure tables.

    Used by the tests to check that each printed verdict follows from the printed numbers.
    """
    tables: dict[str, list[list[str]]] = {}
    current = None
    for line in text.splitlines():
        if line.startswith("### `"):
            current = line.split("`")[1]
            tables[current] = []
        elif current and line.startswith("| ") and not line.startswith("| element"):
            tables[current].append([c.strip() for c in line.strip("|").split("|")])
        elif current and line.startswith("## "):
            current = None
    header = next(line for line in text.splitlines() if line.startswith("| claim | source"))
    labels = [c.strip() for c in header.strip("|").split("|")][3:]
    out: dict[str, dict[str, str]] = {}
    for c in CLAIMS:
        rows = tables[c.measure]
        names = [r[0] for r in rows]
        kinds = [r[1] for r in rows]
        out[c.key] = {}
        for i, label in enumerate(labels):
            home = np.array([float(r[2 + 2 * i]) for r in rows])
            over = np.array([float(r[3 + 2 * i]) for r in rows])
            out[c.key][label] = verdict(
                rule_holds(c, home, names, kinds), rule_holds(c, over, names, kinds)
            )
    return out
