"""lyapforce: certified gains for a force/position controller in elastic contact.

Implements and checks S. Chiaverini and B. Siciliano, *On the stability of a
force/position control scheme for robot manipulators*: the parallel law (16)
(PD on position + gravity compensation + force feed-forward + PI on force) and
its Lyapunov proof, eqs. (26)-(43).

The public names below are re-exported lazily (PEP 562): ``import lyapforce`` loads
only the errors (not numpy: ``lyapforce --help`` imports no more than that and typer); the
specifications, sympy, cvxpy, Pinocchio, python-control and matplotlib are imported by the
first use of a name that needs them.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

from lyapforce.errors import (  # noqa: E402 - cheap, always loaded
    CertificateError,
    InfeasibleError,
    LyapforceError,
    ProofBudgetError,
    ProofCoverageError,
    ProofError,
    ProofSingularError,
    RobotModelError,
    SimulationError,
    SingularWorkspaceError,
    SolverError,
    SolverInaccurateWarning,
    SpecError,
    WorkLimitError,
)

#: Submodule → the names it provides, imported on first attribute access.
_LAZY: dict[str, tuple[str, ...]] = {
    "errors": ('CertificateError', 'InfeasibleError', 'LyapforceError', 'RobotModelError', 'SimulationError', 'SingularWorkspaceError', 'SolverError', 'SolverInaccurateWarning', 'SpecError', 'ProofError', 'ProofBudgetError', 'ProofCoverageError', 'ProofSingularError',),
    "spec": ('DesignSpec', 'Environment', 'GainLimits', 'Gains', 'PlantBounds', 'Problem', 'Range', 'RobotSpec', 'SimulationSpec', 'Task', 'Workspace', 'default_problem', 'load_problem', 'problem_from_dict',),
    "derivation.symbolic": ('derive', 'Derivation', 'EquationCheck',),
    "derivation.results": ('numeric_forms',),  # the shipped derivation results: no sympy import
    "analysis.closedloop": ('StiffnessRange', 'InertiaRange', 'stiffness_range', 'inertia_range', 'assumed_lambda_min', 'closed_loop_matrix', 'lyapunov_matrix', 'rho_window', 'equilibrium',),
    "analysis.conditions": ('CheckResult', 'check', 'check_many', 'linearized_decay_rate', 'verify_certificate',),
    "gains.synthesis": ('RepairResult', 'TuneResult', 'repair', 'tune',),
    "plant.robots": ('OperationalState', 'PointRobot', 'Robot', 'load_robot',),
    "plant.bounds": ('BoundsResult', 'compute_bounds', 'plant_bounds_for',),
    "plant.proof": ('ProvenBounds', 'proven_bounds',),
    "simulation.simulate": ('SensorModel', 'SimulationMetrics', 'SimulationOptions', 'SimulationResult',),
    "simulation.campaign": ('CampaignResult', 'Uncertainty', 'run_campaign',),
    "analysis.grid": ('GainGrid',),
    "analysis.linear": ('LinearizedVerdict', 'RegionComparison', 'linearized_verdict', 'region_comparison',),
    "analysis.polytopic": ('PolytopicCertificate', 'max_decay_rate', 'polytopic_certificate',),
    "analysis.attraction": ('RegionOfAttraction', 'region_of_attraction',),
    "analysis.sampled": ('SampledVerdict', 'max_sample_period', 'sampled_verdict',),
    "analysis.stiffness": ('SamplePeriodConstraint',),
    "analysis.digital_loop": ('DigitalLoop',),
    "status": ('BoundsKind', 'GainSource', 'SamplePeriodStatus', 'Verdict',),
    "gains.workflow": ('Design', 'ProblemBounds', 'design', 'problem_bounds', 'GainChoice', 'choose_gains',),
    "job": ('JobResult', 'run_job',),
    "report": ('write_reports',),
}
_WHERE = {name: module for module, names in _LAZY.items() for name in names}

__all__ = [
    "__version__",
    # errors
    "LyapforceError",
    "SpecError",
    "WorkLimitError",
    "RobotModelError",
    "SingularWorkspaceError",
    "SolverError",
    "InfeasibleError",
    "CertificateError",
    "SimulationError",
    "SolverInaccurateWarning",
    "ProofError",
    "ProofBudgetError",
    "ProofCoverageError",
    "ProofSingularError",
    # specs
    "Gains",
    "PlantBounds",
    "Environment",
    "Task",
    "Range",
    "GainLimits",
    "DesignSpec",
    "RobotSpec",
    "Workspace",
    "SimulationSpec",
    "Problem",
    "load_problem",
    "problem_from_dict",
    "default_problem",
    # robots and bounds
    "Robot",
    "PointRobot",
    "OperationalState",
    "load_robot",
    "BoundsResult",
    "compute_bounds",
    "plant_bounds_for",
    "ProvenBounds",
    "proven_bounds",
    # the closed loop as numbers (F0 (27), P (30), x_inf (12), the rho window, the shared inputs)
    "StiffnessRange",
    "InertiaRange",
    "stiffness_range",
    "inertia_range",
    "assumed_lambda_min",
    "closed_loop_matrix",
    "lyapunov_matrix",
    "rho_window",
    # conditions and synthesis
    "CheckResult",
    "check",
    "check_many",
    "verify_certificate",
    "linearized_decay_rate",
    "TuneResult",
    "RepairResult",
    "tune",
    "repair",
    # the one workflow from a problem to its gains, and the kinds and statuses it reports
    "Design",
    "ProblemBounds",
    "design",
    "problem_bounds",
    "BoundsKind",
    "GainSource",
    "SamplePeriodStatus",
    "Verdict",
    # simulation and campaigns (the function lyapforce.simulation.simulate.simulate is not re-exported:
    # its name is the module's)
    "SimulationResult",
    "SimulationMetrics",
    "SimulationOptions",
    "SensorModel",
    "GainChoice",
    "choose_gains",
    "equilibrium",  # from lyapforce.analysis.closedloop (also importable from lyapforce.simulation.simulate)
    "run_campaign",
    "CampaignResult",
    "Uncertainty",
    # beyond the paper (issue 7): linearised, polytopic, attraction, sampled-data
    "GainGrid",
    "LinearizedVerdict",
    "RegionComparison",
    "linearized_verdict",
    "region_comparison",
    "PolytopicCertificate",
    "polytopic_certificate",
    "max_decay_rate",
    "RegionOfAttraction",
    "region_of_attraction",
    "SampledVerdict",
    "SamplePeriodConstraint",
    "DigitalLoop",
    "sampled_verdict",
    "max_sample_period",
    # the main job and its report (write_reports is imported lazily: matplotlib, jinja2, typst)
    "JobResult",
    "run_job",
    "write_reports",
    # symbolic (imported lazily: sympy is not loaded by 'import lyapforce', nor by numeric_forms)
    "derive",
    "numeric_forms",
    "Derivation",
    "EquationCheck",
]


def __getattr__(name: str) -> Any:  # PEP 562
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'lyapforce' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
