"""The numpy array type aliases of gimbalctl, defined once (typing only, no runtime cost).

Owns: :data:`FloatArray`, :data:`BoolArray`, :data:`IntArray`. Every module that annotates
arrays imports them from here. Must not import anything of gimbalctl (it is the bottom of the
house: rotation maths, planning and the modules above all build on it).
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoolArray", "FloatArray", "IntArray"]

#: A float64 array (angles in rad, quaternions xyzw, times in s, ...).
FloatArray: TypeAlias = NDArray[np.float64]
#: A boolean mask.
BoolArray: TypeAlias = NDArray[np.bool_]
#: An int64 array (sample and waypoint indices).
IntArray: TypeAlias = NDArray[np.int64]
