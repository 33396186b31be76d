"""The compliance layer: elastic elements as virtual joints, the modal problem, the tool error."""

from railflex.compliance.analysis import METHODS, Analysis, ToolError, analyze, tool_error
from railflex.compliance.elastic_model import ElasticModel
from railflex.compliance.element import ComplianceElement
from railflex.compliance.modal import ModalSolution, solve_modes
from railflex.compliance.spec import (
    PRESETS,
    ComplianceSpec,
    InitialConditions,
    auto_spec,
    load_spec_file,
    preset,
    spec_from_dict,
)

__all__ = [
    "METHODS",
    "PRESETS",
    "Analysis",
    "ComplianceElement",
    "ComplianceSpec",
    "ElasticModel",
    "InitialConditions",
    "ModalSolution",
    "ToolError",
    "analyze",
    "auto_spec",
    "load_spec_file",
    "preset",
    "solve_modes",
    "spec_from_dict",
    "tool_error",
]
