"""lyapforce: certified gains for a force/position controller in elastic contact.

Implements and checks S. Chiaverini and B. Siciliano, *On the stability of a
force/position control scheme for robot manipulators*: the parallel law (16)
(PD on position + gravity compensation + force feed-forward + PI on force) and
its Lyapunov proof, eqs. (26)-(43).
"""

from __future__ import annotations

__version__ = "0.1.0"

from .attraction import RegionOfAttraction, region_of_attraction
from .bounds import BoundsResult, compute_bounds, plant_bounds_for
from .campaign import CampaignResult, Uncertainty, run_campaign
from .conditions import CheckResult, check, check_many, linearized_decay_rate, verify_certificate
from .errors import (
    CertificateError,
    InfeasibleError,
    LyapforceError,
    RobotModelError,
    SimulationError,
    SingularWorkspaceError,
    SolverError,
    SolverInaccurateWarning,
    SpecError,
)
from .job import JobResult, run_job
from .linear import LinearizedVerdict, RegionComparison, linearized_verdict, region_comparison
from .polytopic import PolytopicCertificate, max_decay_rate, polytopic_certificate
from .robots import OperationalState, PointRobot, Robot, load_robot
from .sampled import SampledVerdict, SamplePeriodConstraint, max_sample_period, sampled_verdict
from .simulate import (
    GainChoice,
    SensorModel,
    SimulationMetrics,
    SimulationResult,
    choose_gains,
    equilibrium,
)
from .spec import (
    DesignSpec,
    Environment,
    GainLimits,
    Gains,
    PlantBounds,
    Problem,
    Range,
    RobotSpec,
    SimulationSpec,
    Task,
    Workspace,
    default_problem,
    load_problem,
    problem_from_dict,
)
from .synthesis import RepairResult, TuneResult, repair, tune

__all__ = [
    "__version__",
    # errors
    "LyapforceError",
    "SpecError",
    "RobotModelError",
    "SingularWorkspaceError",
    "SolverError",
    "InfeasibleError",
    "CertificateError",
    "SimulationError",
    "SolverInaccurateWarning",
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
    # simulation and campaigns (the function lyapforce.simulate.simulate is not re-exported:
    # its name is the module's)
    "SimulationResult",
    "SimulationMetrics",
    "SensorModel",
    "GainChoice",
    "choose_gains",
    "equilibrium",
    "run_campaign",
    "CampaignResult",
    "Uncertainty",
    # beyond the paper (issue 7): linearised, polytopic, attraction, sampled-data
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
    "sampled_verdict",
    "max_sample_period",
    # the main job and its report (write_reports is imported lazily: matplotlib, jinja2, typst)
    "JobResult",
    "run_job",
    "write_reports",
    # symbolic (imported lazily: sympy is not loaded by 'import lyapforce')
    "derive",
    "numeric_forms",
    "Derivation",
    "EquationCheck",
]

#: Names re-exported lazily from :mod:`lyapforce.symbolic`.
_SYMBOLIC_NAMES = ("derive", "numeric_forms", "Derivation", "EquationCheck")


def __getattr__(name: str):  # PEP 562: load lyapforce.symbolic (and sympy) on first use
    if name in _SYMBOLIC_NAMES:
        from . import symbolic

        return getattr(symbolic, name)
    if name == "write_reports":
        from .report import write_reports

        return write_reports
    raise AttributeError(f"module 'lyapforce' has no attribute {name!r}")
