"""The project's own exception types.

Every error raised on bad input is one of these, with a message that names what was wrong and
the numbers involved.
"""


class DxGripError(Exception):
    """Base class of all drake-dxgrip errors."""


class GeometryError(DxGripError, ValueError):
    """Bad input to, or failure of, a surface or geodesic computation."""


class RollingError(DxGripError, ValueError):
    """Bad input to, or failure of, the rolling kinematics."""


class PlanningError(DxGripError):
    """A planning problem that cannot be solved as posed (collisions, unreachable goals,
    tolerances beyond the move budget); the message names the cause and the numbers."""


class ScenarioError(DxGripError, ValueError):
    """A malformed scenario file or text: unknown key, wrong type, impossible value."""


class GripperError(DxGripError, ValueError):
    """A gripper configuration that cannot be reached, or a plant or model the gripper cannot be
    built into; the message gives the numbers and what to do."""


class ObjectModelError(DxGripError, ValueError):
    """A malformed object spec, or an object file that cannot be modelled (not watertight, not
    star-shaped from its centre, missing); the message names the problem and the numbers."""


class SensorError(DxGripError, ValueError):
    """Bad sensor configuration."""


class ControllerError(DxGripError, ValueError):
    """Bad controller configuration."""


class ExplorationError(DxGripError, ValueError):
    """Bad configuration of an exploration system or task."""


class ExecutionError(DxGripError):
    """A manoeuvre the gripper cannot start: no grasp to execute from (it did not form, or was
    lost while settling); the message says what happened."""


class ReconstructionError(DxGripError, ValueError):
    """Bad input to, or an ill-posed instance of, a shape reconstruction (too few samples or too
    little coverage for the degree, a negative regularisation, points that are not finite or
    sit at the origin); the message gives the numbers and what to do."""


class OutputError(DxGripError, ValueError):
    """An output path that cannot or must not be written (a missing or read-only directory, a
    directory as the path, the wrong extension for the kind of file, an input of the same
    command); the message names the option, the path and what to give instead."""


class SweepError(DxGripError, ValueError):
    """A sweep that cannot run: a sweep file with an unknown key, a value of the wrong type, an
    empty grid axis or no cells, a cell whose scenarios are invalid, an unknown engine or an
    engine that is not installed; the message names the field, the cell or the engine."""
