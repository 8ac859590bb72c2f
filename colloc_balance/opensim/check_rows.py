"""One row of ``check-model``: a quantity compared with OpenSim, its error, tolerance and why."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Row:
    name: str
    error: float
    tolerance: float
    unit: str
    why: str
    detail: str = ""

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.error)) and self.error <= self.tolerance
