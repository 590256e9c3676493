"""The decorator of the compiled inner kernels of the robot models.

``kernel`` compiles a function that allocates nothing (its caller passes every work array):
numba then keeps no reference counts of the arrays it views or passes on (numba's NRT), which on
these small matrices cost more than the arithmetic (a step of the 3R env 28 % less). Functions
that allocate (the batched ``tree_terms``, the env's entry kernels) stay plain ``njit``.

A flag a kernel passes as a constant is written ``np.True_`` or ``np.False_``, a code
``np.int64(...)``: numba gives a literal ``True`` or ``0`` a type of its own and compiles the
callee once more for it, beside the run-time bool of its other callers (the URDF tree and the
inverses compiled twice in each env kernel: 20 s of a 60 s compile).
"""

from __future__ import annotations

from numba import njit

#: njit for a kernel that allocates no array (``_nrt=False``: no reference counting)
kernel = njit(error_model="numpy", _nrt=False)  # type: ignore[call-overload]  # private option
#: a :data:`kernel` that numba inlines where it is called: a small kernel or a wrapper costs no
#: library of its own, which LLVM optimises again in every caller it is linked into
inlined = njit(error_model="numpy", _nrt=False, inline="always")  # type: ignore[call-overload]


def compile_time_choice(stub):
    """Make the decorated function numba's overload of ``stub``: where a kernel calls ``stub``
    with constant arguments, it gets their literal types (``prefer_literal``) and returns the
    implementation for those constants, so the kernel compiles that implementation alone.
    ``stub.compiled_by`` names it for the cache key (:func:`ikgym.envs.jit.kernel_digest`)."""
    from numba.extending import overload

    def register(choose):
        options = {"error_model": "numpy", "_nrt": False}  # kernel's options
        overload(stub, prefer_literal=True, inline="always",
                 jit_options=options)(choose)  # type: ignore[arg-type]
        stub.compiled_by = choose
        return choose

    return register


def constant(arg, name: str):
    """The value of the literal type ``arg`` of :func:`compile_time_choice`'s argument ``name``;
    a TypingError where a kernel passes a run-time value."""
    from numba.core import errors, types

    if not isinstance(arg, types.Literal):
        raise errors.TypingError(f"{name} must be a constant where a kernel passes it, not {arg}")
    return arg.literal_value
