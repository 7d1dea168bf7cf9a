"""The built-in robots: one table of names and metadata that every other module reads.

Validation (:class:`lyapforce.spec.RobotSpec`), the model factory
(:func:`lyapforce.plant.robots.load_robot`), the CLI's help and checks, the documentation's
robot pages and the tests all take the built-in names, titles, frames, offered joint counts
and lockable joints from :data:`BUILTIN_ROBOTS`. A new built-in robot is its builder in
:mod:`lyapforce.plant.robots` (named by :attr:`RobotEntry.builders`), one entry here and its
test.

The module is pure data (it imports nothing of lyapforce), so it sits at the bottom of the
layers, below :mod:`lyapforce.spec`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "RobotEntry", "BUILTIN_ROBOTS", "builtin_names", "entry", "URDF_NAME", "URDF_DOFS", "WORST_BRANCH",
    "ARM_BRANCHES", "NO_OFFSET_BRANCHES", "SINGLE_BRANCH", "WRIST_BRANCHES", "ARM6_BRANCHES",
]

Vec3 = tuple[float, float, float]

#: ``workspace.branch`` meaning "bound every reachable IK branch and keep the worst case".
WORST_BRANCH = "worst"
#: Shoulder × elbow branches of an arm whose shoulder has a lateral offset (UR5, Puma 560);
#: the geometric definition is in :mod:`lyapforce.plant.robots` ("Inverse-kinematics branches").
ARM_BRANCHES = ("left_up", "left_down", "right_up", "right_down")
#: The same for an arm without lateral offset (Panda reduced model): front/back is the side
#: of the waist axis the arm plane faces, by the orientation of the model's joint-2 axis.
NO_OFFSET_BRANCHES = ("front_up", "front_down", "back_up", "back_down")
#: The one branch of a model whose IK has a single solution (the point model) or whose
#: first three joints are not a waist and two parallel joints.
SINGLE_BRANCH = "single"
#: Wrist branches of a 6-joint arm (:mod:`lyapforce.plant.operational`): ``noflip`` when
#: ``(a₄ × a₅) · a₆ > 0`` for the last three joint axes, ``flip`` when ``< 0``.
WRIST_BRANCHES = ("noflip", "flip")
#: Shoulder × elbow × wrist branches of a 6-joint arm with a lateral shoulder offset (UR5,
#: Puma 560 with all six joints): up to eight inverse-kinematics solutions of a pose.
ARM6_BRANCHES = tuple(f"{b}_{w}" for b in ARM_BRANCHES for w in WRIST_BRANCHES)


@dataclass(frozen=True)
class RobotEntry:
    """One built-in robot model.

    Attributes
    ----------
    name : str
        ``robot.name`` / ``--robot`` value.
    title : str
        Human title (documentation page heading).
    builders : tuple of (int, str)
        For each number of active joints offered (``robot.dof``, ``--dof``), the name of the
        builder function: in :mod:`lyapforce.plant.robots` for 3 joints, in
        :mod:`lyapforce.plant.operational` for 6; the first is the default.
    frame : str
        Default operational frame of the 3-joint model (a 6-joint builder has its own default
        tool frame).
    frames : tuple of str
        The only frames accepted (empty: any frame of the model, checked when it is built).
    lockable : tuple of str
        Joints whose lock values the user may set (``robot.lock``); empty: the model fixes
        its own locked joints.
    lock_values : int
        How many ``robot.lock_values`` it takes (0: none accepted).
    branches : tuple of (int, tuple of str)
        For each number of active joints offered, the model's inverse-kinematics branches
        (``workspace.branch``, ``--branch``; besides ``worst``), as its model's
        ``branch_names`` lists them (a test compares the two).
    description : str
        One sentence on what the model is.
    suggested_box : ((3,), (3,)) or None
        A reachable box (lower, upper, m) used when no workspace is given, for a built-in
        whose base frame makes the default problem's box a poor fit; None: the default box.
    """

    name: str
    title: str
    builders: tuple[tuple[int, str], ...]
    frame: str
    description: str
    frames: tuple[str, ...] = ()
    lockable: tuple[str, ...] = ()
    lock_values: int = 0
    branches: tuple[tuple[int, tuple[str, ...]], ...] = ()
    suggested_box: tuple[Vec3, Vec3] | None = None

    @property
    def dofs(self) -> tuple[int, ...]:
        """The numbers of active joints offered, the default first."""
        return tuple(d for d, _ in self.builders)

    @property
    def default_dof(self) -> int:
        """The number of active joints used when ``robot.dof`` is not given."""
        return self.builders[0][0]

    def branch_names(self, dof: int) -> tuple[str, ...]:
        """The model's inverse-kinematics branches with ``dof`` active joints (empty: not listed)."""
        return dict(self.branches).get(dof, ())

    def builder(self, dof: int) -> str:
        """The name of the builder of ``dof`` active joints in :mod:`lyapforce.plant.robots`.

        Raises
        ------
        KeyError
            When this robot does not offer ``dof`` joints (callers validate first).
        """
        for d, b in self.builders:
            if d == dof:
                return b
        raise KeyError(dof)


#: Every built-in robot, in the order of their documentation pages.
BUILTIN_ROBOTS: tuple[RobotEntry, ...] = (
    RobotEntry(
        name="ur5",
        title="UR5",
        builders=((3, "ur5"), (6, "ur5_arm6")),
        frame="tool0",
        lockable=("wrist_1_joint", "wrist_2_joint", "wrist_3_joint"),
        lock_values=3,
        branches=((3, ARM_BRANCHES), (6, ARM6_BRANCHES)),
        description="Universal Robots UR5 from example-robot-data: three joints with the wrist "
        "locked (position), or all six (position and orientation).",
    ),
    RobotEntry(
        name="panda",
        title="Franka Panda (reduced)",
        builders=((3, "panda"), (6, "panda_arm6")),
        frame="panda_hand_tcp",
        branches=((3, NO_OFFSET_BRANCHES), (6, (SINGLE_BRANCH,))),
        description="Franka Emika Panda from example-robot-data reduced to joints 1, 2 and 4 "
        "(position), or made non-redundant with joint 3 locked at 0 rad (position and orientation).",
    ),
    RobotEntry(
        name="puma560",
        title="Puma 560",
        builders=((3, "puma560"), (6, "puma560_arm6")),
        frame="wrist_center",
        branches=((3, ARM_BRANCHES), (6, ARM6_BRANCHES)),
        description="Unimation Puma 560 built from its published parameters: three joints with "
        "the wrist locked (position), or all six (position and orientation).",
        suggested_box=((0.35, -0.1, 0.1), (0.55, 0.1, 0.2)),
    ),
    RobotEntry(
        name="point",
        title="Point model",
        builders=((3, "point"),),
        frame="tool",
        frames=("tool",),
        branches=((3, (SINGLE_BRANCH,)),),
        description="An analytic Cartesian mechanism with closed-form inertia and exact bounds.",
    ),
)

#: ``robot.name`` of a model read from a URDF file (not a built-in).
URDF_NAME = "urdf"
#: The numbers of active joints a URDF model may be reduced to: 3 (position) or 6 (position
#: and orientation).
URDF_DOFS = (3, 6)


def builtin_names() -> tuple[str, ...]:
    """The built-in names, in table order."""
    return tuple(e.name for e in BUILTIN_ROBOTS)


def entry(name: str) -> RobotEntry | None:
    """The entry of built-in ``name`` (case as given), or None when there is none.

    Parameters
    ----------
    name : str
        The built-in's name (``"ur5"``).

    Returns
    -------
    RobotEntry or None
    """
    for e in BUILTIN_ROBOTS:
        if e.name == name:
            return e
    return None
