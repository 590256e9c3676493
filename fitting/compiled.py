"""Compiled (numba) kernels of the Ritz bases (:mod:`~.bases`) for one configuration at a time:
the augmenting map h(q) = C^T phi(q) and its Jacobian Dh(q) = C^T D phi(q), allocation-free,
for the inner loops of the env engine and the path planner. The basis is a run-time argument
(``basis`` codes, exponents ``E``: :func:`~.bases.compiled_basis`); the tests hold the kernels
to the numpy bases."""

from __future__ import annotations

import numpy as np

from ..robots.inner import kernel
from .bases import BASIS_CODES as BASIS_CODES  # the kernels' basis codes (in bases: no numba)
from .bases import compiled_basis as compiled_basis


@kernel
def augmenting_values(basis, E, C, q, h):
    """h(q) = C^T phi(q) into h (s,) for the coefficients C (p, s) of the Ritz basis ``basis``:
    linear phi = q; polynomial q^a (exponents E (p, n)); Fourier [q,] sin(k q_j), cos(k q_j),
    rows k-major (as :func:`augmenting_jacobian`)."""
    s_, n, p = h.shape[0], q.shape[0], C.shape[0]
    for k in range(s_):
        h[k] = 0.0
    for r in range(p):
        if basis[0] == 0:
            phi = q[r]
        elif basis[0] == 1:
            phi = 1.0
            for j in range(n):
                phi *= q[j] ** E[r, j]
        else:
            r0 = n if basis[2] else 0
            if r < r0:
                phi = q[r]
            else:
                o, j = divmod(r - r0, n)
                order = basis[1]
                phi = np.sin((o + 1) * q[j]) if o < order else np.cos((o - order + 1) * q[j])
        for k in range(s_):
            h[k] += C[r, k] * phi


@kernel
def augmenting_jacobian(basis, E, C, q, Dh):
    """Dh(q) = C^T D phi(q) into Dh (s, n) for the coefficients C (p, s) of the Ritz basis
    ``basis`` (:mod:`ikgym.fitting.bases`): linear D phi = I; polynomial (exponents E (p, n))
    d q^a / d q_j = a_j q_j^(a_j - 1) prod_{i != j} q_i^(a_i); Fourier [q,] sin(k q_j),
    cos(k q_j), rows k-major, with derivatives k cos(k q_j), -k sin(k q_j) on the diagonal."""
    s_, n = Dh.shape
    p = C.shape[0]
    for k in range(s_):
        for j in range(n):
            Dh[k, j] = 0.0
    if basis[0] == 0:
        for k in range(s_):
            for j in range(n):
                Dh[k, j] = C[j, k]
        return
    if basis[0] == 1:
        for r in range(p):
            for j in range(n):
                e = E[r, j]
                if e == 0:
                    continue
                d = e * q[j] ** (e - 1)
                for i in range(n):
                    if i != j:
                        d *= q[i] ** E[r, i]
                for k in range(s_):
                    Dh[k, j] += C[r, k] * d
        return
    order, r0 = basis[1], n if basis[2] else 0
    for j in range(n):
        if basis[2]:
            for k in range(s_):
                Dh[k, j] += C[j, k]
        for o in range(1, order + 1):
            rs, rc = r0 + (o - 1) * n + j, r0 + order * n + (o - 1) * n + j
            ds, dc = o * np.cos(o * q[j]), -o * np.sin(o * q[j])
            for k in range(s_):
                Dh[k, j] += C[rs, k] * ds + C[rc, k] * dc
