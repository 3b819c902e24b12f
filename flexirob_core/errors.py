"""Exceptions of flexirob_core, one name per kind of failure.

Every error that a user can cause (a bad file, bad data, an unreachable target) derives from
:class:`FlexirobError`, so the CLI and the app can print it as one clear line.
"""

from __future__ import annotations


class FlexirobError(Exception):
    """Base class of every error flexirob reports to a user."""


class RobotModelError(FlexirobError):
    """A URDF cannot be loaded or lacks a frame the model needs."""


class JointConventionError(RobotModelError):
    """A file names an unknown joint convention, or joint data cannot be converted between conventions."""


class BackendError(FlexirobError):
    """A robot backend got a bad command: an unknown link, or a torque/force of the wrong shape."""


class SceneError(FlexirobError):
    """A scene file is malformed. The message names the file, the field and the problem."""


class DatasetError(FlexirobError):
    """Training data is unusable: empty, non-finite, wrong shape, or too few samples."""


class LearnerError(FlexirobError):
    """A learner is used wrongly (predict before fit) or its parameters cannot be imported."""


class TrainingCancelled(FlexirobError):
    """A training run was cancelled by its caller."""


class SessionError(FlexirobError):
    """A session file is corrupt, of the wrong version, or fails validation."""


class ExportError(FlexirobError):
    """A session cannot be exported: the output cannot be written, or the session's robot is unknown."""


class UnreachableTarget(FlexirobError):
    """A commanded end-effector target lies outside what the robot can reach."""


class EvaluationError(FlexirobError):
    """The session cannot be evaluated (no areas, overlapping areas, no model)."""


class CommandRefused(FlexirobError):
    """An explicit command does not apply in the current mode (the message says why)."""


class GuidedPullError(FlexirobError):
    """A guided pull (cell/guided_pull.py) with a non-finite point or a speed or time out of range."""


class TutorError(FlexirobError):
    """The tutor could not get the robot into the wanted mode or posture."""


class TrainingError(LearnerError):
    """The training process failed: it crashed, or ``fit`` raised an unexpected exception."""


class ExecutionRefused(FlexirobError):
    """The robot is not in a state to execute (e.g. an area is being recorded)."""


class SweepError(FlexirobError):
    """A sweep cannot run: its output folder is unusable or the Dask scheduler is unreachable."""


class SweepSpecError(SweepError):
    """A sweep spec is invalid; the message names the field (e.g. ``grid.learners[2]``) and the problem."""


# --- raised by the application layer (app/): the CLI and the browser tool ----------------------


class AppError(FlexirobError):
    """A command from the page does not apply now (the message says why)."""


class DragRefused(AppError):
    """Another tab is dragging the robot."""


class ArgumentValueError(FlexirobError):
    """A command-line argument has a bad value."""


class ServeError(FlexirobError):
    """The server could not start."""
