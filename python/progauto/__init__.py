"""progauto: progressive automation of kinesthetic teaching.

A person teaches a robot a repetitive task by guiding it; after the first demonstration
the robot replays what it learned as a synchronised Dynamic Movement Primitive, offers
penetrable virtual fixtures around it, and grows stiffer as the person's corrections fade,
until it runs the task alone. An energy tank keeps the loop passive. This package is the
reference implementation of Dimeas, Kastritsi, Papageorgiou and Doulgeri, "Kinesthetic
Guidance Utilizing DMP Synchronization and Assistive Virtual Fixtures for Progressive
Automation" (Robotica); equation numbers in the docs are the paper's.

The per-cycle mathematics runs in a Rust core (:mod:`progauto._core`); this package adds the
MuJoCo plant, the Pinocchio dynamics model, a simulated operator, scenarios and figures.
"""

from __future__ import annotations

from . import errors
from ._core import (
    MODES,
    SIGNALS,
    CartesianDmp,
    Controller,
    Params,
    StepRecord,
    TaskSpace,
    __version__,
    quaternion_error,
    signal_length,
    storage_rate,
    task_space,
)
from .errors import (
    DemonstrationError,
    InvalidArgumentError,
    NonFiniteError,
    NonUnitQuaternionError,
    NotPositiveDefiniteError,
    ParameterError,
    ProgautoError,
    RecordingFullError,
    ShapeError,
    SkillFileError,
    StateError,
)
from .record import SignalLog, signal_slices

__all__ = [
    "MODES",
    "SIGNALS",
    "CartesianDmp",
    "Controller",
    "DemonstrationError",
    "InvalidArgumentError",
    "NonFiniteError",
    "NonUnitQuaternionError",
    "NotPositiveDefiniteError",
    "ParameterError",
    "Params",
    "ProgautoError",
    "RecordingFullError",
    "ShapeError",
    "SignalLog",
    "SkillFileError",
    "StateError",
    "StepRecord",
    "TaskSpace",
    "__version__",
    "errors",
    "quaternion_error",
    "signal_length",
    "signal_slices",
    "storage_rate",
    "task_space",
]
