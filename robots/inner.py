"""The decorator of the compiled inner kernels of the robot models.

``kernel`` compiles a function that allocates nothing (its caller passes every work array):
numba then keeps no reference counts of the arrays it views or passes on (numba's NRT), which on
these small matrices cost more than the arithmetic (a step of the 3R env 28 % less). Functions
that allocate (the batched ``tree_terms``, the env's entry kernels) stay plain ``njit``.
"""

from __future__ import annotations

from numba import njit

#: njit for a kernel that allocates no array (``_nrt=False``: no reference counting)
kernel = njit(error_model="numpy", _nrt=False)  # type: ignore[call-overload]  # private option
