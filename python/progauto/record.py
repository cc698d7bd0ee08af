"""Logging every signal of the step record at 1 kHz without per-step allocations.

``Controller.record_into(buf)`` writes all signals of the last step into a caller-owned
float64 row, in the order of :data:`progauto.SIGNALS`; :class:`SignalLog` preallocates the
rows and splits them back into named arrays.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._core import MODES, SIGNALS, Controller, signal_length

__all__ = ["SignalLog", "signal_slices"]


def signal_slices() -> dict[str, slice]:
    """Column slices of every signal in a record row, by name."""
    out: dict[str, slice] = {}
    i = 0
    for name, n in SIGNALS:
        out[name] = slice(i, i + n)
        i += n
    return out


class SignalLog:
    """A preallocated log of step records (one row per control cycle).

    >>> log = SignalLog(capacity=1000)
    >>> # in the loop: ctrl.step_into(...); log.append(ctrl, t)
    """

    def __init__(self, capacity: int) -> None:
        if capacity <= 0:
            raise ValueError(f"`capacity` must be > 0, got {capacity}")
        self.width = signal_length()
        self.rows: NDArray[np.float64] = np.zeros((int(capacity), self.width))
        self.time: NDArray[np.float64] = np.zeros(int(capacity))
        self.n = 0
        self._slices = signal_slices()

    def append(self, ctrl: Controller, t: float) -> None:
        """Records the last step of ``ctrl`` at time ``t`` (grows by doubling when full)."""
        if self.n >= self.rows.shape[0]:
            self.rows = np.concatenate([self.rows, np.zeros_like(self.rows)])
            self.time = np.concatenate([self.time, np.zeros_like(self.time)])
        ctrl.record_into(self.rows[self.n])
        self.time[self.n] = t
        self.n += 1

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        """The signal ``name`` over the logged cycles: (n,) for scalars, (n, k) otherwise."""
        s = self._slices[name]
        col = self.rows[: self.n, s]
        return col[:, 0] if s.stop - s.start == 1 else col

    def modes(self) -> list[str]:
        """Mode names per cycle."""
        return [MODES[int(m)] for m in self["mode"]]

    def as_dict(self) -> dict[str, Any]:
        """All signals by name, plus ``t``."""
        d: dict[str, Any] = {name: self[name].copy() for name in self._slices}
        d["t"] = self.time[: self.n].copy()
        return d

    def save(self, path: str | Path, **extra: Any) -> None:
        """Writes ``log.npz`` with every signal (and any extra arrays)."""
        np.savez_compressed(path, **self.as_dict(), **extra)
