"""The exception tree of progauto.

Every error raised by progauto is a :class:`ProgautoError`. Errors caused by a bad
argument also subclass :class:`ValueError`, so ``except ValueError`` works as usual.
Each message names the argument, the value received and what is allowed.

::

    ProgautoError
    ├── InvalidArgumentError (ValueError)
    │   ├── NonFiniteError            NaN or inf where a finite number is needed
    │   ├── ShapeError                wrong shape, length or dtype
    │   ├── NonUnitQuaternionError    |q| off by more than 1e-6
    │   ├── NotPositiveDefiniteError  Lambda_x (or M) not symmetric positive definite
    │   ├── ParameterError            a Params value out of range
    │   └── DemonstrationError        too short, non-increasing timestamps
    ├── StateError                    a teaching call not allowed in the current state
    ├── RecordingFullError            the preallocated demonstration buffer is full
    └── SkillFileError (ValueError)   a corrupt, truncated or wrong-version skill file
"""

from __future__ import annotations

__all__ = [
    "ProgautoError",
    "InvalidArgumentError",
    "NonFiniteError",
    "ShapeError",
    "NonUnitQuaternionError",
    "NotPositiveDefiniteError",
    "ParameterError",
    "DemonstrationError",
    "StateError",
    "RecordingFullError",
    "SkillFileError",
]


class ProgautoError(Exception):
    """Base class of every error raised by progauto."""


class InvalidArgumentError(ProgautoError, ValueError):
    """An argument is invalid (also a ``ValueError``)."""


class NonFiniteError(InvalidArgumentError):
    """A NaN or infinite number where a finite one is needed."""


class ShapeError(InvalidArgumentError):
    """An array of the wrong shape, length or dtype, or not an array of numbers."""


class NonUnitQuaternionError(InvalidArgumentError):
    """A quaternion whose norm differs from 1 by more than 1e-6."""


class NotPositiveDefiniteError(InvalidArgumentError):
    """A matrix that must be symmetric positive definite is not."""


class ParameterError(InvalidArgumentError):
    """A parameter value outside its allowed range."""


class DemonstrationError(InvalidArgumentError):
    """A demonstration that cannot be fitted (too short, timestamps not increasing)."""


class StateError(ProgautoError):
    """A teaching call that the supervisor's current state does not allow."""


class RecordingFullError(ProgautoError):
    """The preallocated demonstration buffer is full (``Params.recording_capacity``)."""


class SkillFileError(ProgautoError, ValueError):
    """A skill file that is corrupt, truncated or of another format version."""
