"""Mode pairing: the modal assurance criterion between two sets of mode shapes and the
pairing that maximises the total MAC (the Hungarian algorithm), as used to compare a
body's, a chain's or another tool's modes with the full model's."""

from __future__ import annotations

import numpy as np


def mac_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC between the columns of ``a`` (n, ka) and ``b`` (n, kb)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    num = (a.T @ b) ** 2
    den = np.outer(np.einsum("ij,ij->j", a, a), np.einsum("ij,ij->j", b, b))
    return num / np.maximum(den, 1e-300)


def pair_modes(mac: np.ndarray) -> list[tuple[int, int, float]]:
    """Pairs (i, j, MAC) maximising the total MAC (Hungarian algorithm)."""
    from scipy.optimize import linear_sum_assignment

    rows, cols = linear_sum_assignment(-mac)
    return sorted((int(i), int(j), float(mac[i, j])) for i, j in zip(rows, cols, strict=True))
