"""Small array helpers shared by the core (no physics here)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ['clip', 'fit']


def clip(x: ArrayLike, low: ArrayLike, high: ArrayLike) -> np.ndarray:
    """Clip ``x`` to [low, high] (nan stays nan).

    Same result as ``np.clip`` without its dispatch overhead, which dominates on the 0-d arrays
    of a single robot (the nodes call the core once per control period).
    """
    return np.minimum(np.maximum(x, low), high)


def fit(x: ArrayLike, shape: tuple[int, ...], dtype: type) -> np.ndarray:
    """Return ``x`` as an array of ``shape`` and ``dtype`` (never a read-only broadcast view)."""
    arr = np.asarray(x)
    if arr.shape == shape:
        return arr.astype(dtype, copy=arr.dtype != dtype)
    return np.broadcast_to(arr, shape).astype(dtype)
