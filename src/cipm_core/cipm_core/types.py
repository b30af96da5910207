"""The array types of cipm's signatures (one definition for every package)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["FloatArray"]

#: A float64 array; its shape and units are in each docstring.
FloatArray = NDArray[np.float64]
