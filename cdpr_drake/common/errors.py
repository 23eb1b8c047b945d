"""The error family of cdpr-drake.

Every error a user can cause (a bad robot file, an unreachable waypoint, a
malformed data set) is a :class:`CdprError` whose message names the item and
says what is wrong, so the CLI can print it on one line.
"""


class CdprError(Exception):
    """Base class of every error cdpr-drake raises on purpose."""


class RobotModelError(CdprError, ValueError):
    """A robot description is invalid (shape, value or unknown field)."""


class RobotFileError(RobotModelError):
    """A robot file cannot be read; the message starts with the file name."""


class KinematicsError(CdprError, ValueError):
    """A pose or cable-length input is invalid (shape or non-finite value)."""


class TrajectoryError(CdprError, ValueError):
    """A waypoint or trajectory request is invalid or unreachable."""


class StaticsError(CdprError, ValueError):
    """A tension-distribution request is invalid."""


class CableModelError(CdprError, ValueError):
    """A cable or catenary asked for with impossible parameters (a non-positive length or stiffness)."""


class PlanError(CdprError, ValueError):
    """A building plan is invalid, or cannot be built by the robot; the message names the wall."""


class CalibrationError(CdprError, ValueError):
    """Calibration data or settings are invalid."""


class FaultError(CdprError, ValueError):
    """A fault specification is invalid."""


class ConfigError(CdprError, ValueError):
    """A simulation setting is invalid."""


class WorkspaceError(CdprError, ValueError):
    """A workspace request is invalid."""


class OutputError(CdprError, OSError):
    """An output location cannot be written."""


class ExperimentError(CdprError, ValueError):
    """A sweep specification is invalid, or its output folder holds another sweep."""


class HostError(CdprError, ValueError):
    """A server address that is malformed, unknown or not this machine's."""


class ArgumentError(CdprError, TypeError):
    """A public function was given the wrong kind of object (None or a name where a robot belongs)."""


class SettingsRenamedWarning(FutureWarning):
    """A setting given by an earlier release's name (a flat key such as ``ea_error``, now ``plant.ea_error``):
    it still works for one release. A FutureWarning, so that a script's or a settings file's user sees it."""
