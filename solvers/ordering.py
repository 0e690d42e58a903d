"""Reverse Cuthill-McKee ordering of a symmetric sparse matrix, for the banded solvers.

A line's stiffness and mass are narrow-banded once their DOF are ordered by reverse
Cuthill-McKee (Cuthill and McKee, 1969; George, 1971): half-bandwidth 12 for a planar
line, a few tens in 3D. The eigen-solver's banded LU (:mod:`solvers.modes`), its compiled
LDL^T (:mod:`solvers.banded`) and the interaction's banded Cholesky (:mod:`solvers.dynamics`)
all start from this one ordering. scipy only: importing it compiles nothing.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def rcm_band(A: sp.spmatrix) -> tuple[np.ndarray, sp.coo_matrix, int]:
    """A symmetric matrix reordered by reverse Cuthill-McKee: ``(perm, A[perm][:, perm]
    as COO, half-bandwidth)``."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    A = A.tocsr()
    p = reverse_cuthill_mckee(A, symmetric_mode=True)
    B = A[p][:, p].tocoo()
    return p, B, int(np.max(np.abs(B.row - B.col))) if B.nnz else 0
