"""The Ritz fit (paper Section 4.2) of an extended Jacobian close to the DC inverse."""

from typing import TYPE_CHECKING

from ..robots.lazy import attach

if TYPE_CHECKING:  # the names below, for the type checker; at run time they load on first use
    from .augmenting_map import SCHEMA, AugmentingMap
    from .bases import BASES, Basis, Fourier, Linear, Polynomial, from_spec, make_basis
    from .exceptions import IllConditionedError
    from .functional import Integrands, approximation_error, integrands, ritz_matrices
    from .quadrature import gauss_legendre, sobol
    from .regions import Box
    from .ritz import FitReport, fit

__getattr__, __dir__ = attach(__name__, {
    "SCHEMA": "augmenting_map", "AugmentingMap": "augmenting_map",
    **dict.fromkeys(("BASES", "Basis", "Fourier", "Linear", "Polynomial", "from_spec",
                     "make_basis"), "bases"),
    "IllConditionedError": "exceptions",
    **dict.fromkeys(("Integrands", "approximation_error", "integrands", "ritz_matrices"),
                    "functional"),
    "gauss_legendre": "quadrature", "sobol": "quadrature", "Box": "regions",
    "FitReport": "ritz", "fit": "ritz",
})
__all__ = [
    "BASES", "SCHEMA", "AugmentingMap", "Basis", "Box", "FitReport", "Fourier",
    "IllConditionedError", "Integrands", "Linear", "Polynomial", "approximation_error", "fit",
    "from_spec", "gauss_legendre", "integrands", "make_basis", "ritz_matrices", "sobol",
]
