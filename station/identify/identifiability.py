r"""Which parameters the data can identify: the numerical base parameter set.

The Jacobian J (N x p) of the cable lengths is column-scaled to unit norm (so mm and rad
columns compare), then factorised with column pivoting, J_s P = Q R (Businger & Golub;
Golub & Van Loan, "Matrix Computations", 5.4.1). Pivots with |R_kk| <= rtol mark columns
that are (numerically) linear combinations of the columns chosen before them: those
parameters are held at nominal and reported with the parameters they depend on. The
condition number is that of the scaled Jacobian restricted to the base set.

Exact dependencies make exact ties: at nominal, theta5 and a5 of a spherical wrist move
the hook along the same line, so their scaled columns are equal. LAPACK's pivoting breaks
such a tie by rounding noise, which made the base set (and with a sloppy pose set, the
whole fit) change with the last bits of the Jacobian. The pivoting here is done in Python
(31 columns) and breaks ties, pivots within TIE_RTOL of the largest, in favour of the
column later in the parameter vector: the hook offset before the flange's DH values, and a
joint's theta before its alpha, d and a. That is the usual convention, since the tool
offset and the joint zero offsets are where the real errors sit.

`forced` columns (the cable anchor and zero, which every fit needs) always enter the base
set: the other columns are first projected onto the complement of their span, so a
kinematic parameter that only duplicates the anchor is the one held at nominal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.model.held import Held, HoldCause

DEFAULT_RTOL = 1e-5
TIE_RTOL = 1e-8


def pivoted_order(columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column order of QR with column pivoting and the pivots |R_kk| (Gram-Schmidt with
    reorthogonalisation); ties within TIE_RTOL go to the highest column index."""
    rest = np.array(columns, float)
    remaining = list(range(rest.shape[1]))
    order, pivots = [], []
    for _ in range(min(rest.shape)):
        norms = np.linalg.norm(rest[:, remaining], axis=0)
        largest = norms.max()
        if largest == 0.0:
            break
        pick = remaining[int(np.flatnonzero(norms >= largest * (1.0 - TIE_RTOL))[-1])]
        q = rest[:, pick] / np.linalg.norm(rest[:, pick])
        remaining.remove(pick)
        for _ in range(2):  # twice is enough (Giraud et al., Numer. Math. 2005)
            rest[:, remaining] -= np.outer(q, q @ rest[:, remaining])
        order.append(pick)
        pivots.append(largest)
    return np.array(order + remaining, int), np.array(pivots + [0.0] * len(remaining))


@dataclass(frozen=True)
class Identifiability:
    """The base set (indices into the candidate columns) and why each of the rest was
    dropped (`station.model.held.Held`: no effect, or a combination of which columns)."""

    base: np.ndarray
    dropped: dict[int, Held]
    condition_number: float


def base_parameters(
    jac: np.ndarray,
    names: list[str],
    candidates: np.ndarray,
    forced: np.ndarray | None = None,
    rtol: float | None = None,
) -> Identifiability:
    """Choose the identifiable subset of `candidates` (column indices of jac), always
    keeping `forced` (column indices too, not among the candidates)."""
    rtol = DEFAULT_RTOL if rtol is None else rtol
    forced = np.array([], int) if forced is None else np.asarray(forced, int)
    candidates = np.setdiff1d(np.asarray(candidates, int), forced)
    norms = np.linalg.norm(jac, axis=0)
    norms[norms == 0] = 1.0
    scaled = jac / norms
    dropped: dict[int, Held] = {}
    live = [int(k) for k in candidates if np.linalg.norm(jac[:, k]) > 1e-12 * norms.max()]
    for k in set(candidates.tolist()) - set(live):
        dropped[k] = Held(HoldCause.NO_EFFECT)
    rest = scaled[:, live]
    if forced.size:
        q_forced, _ = np.linalg.qr(scaled[:, forced])
        rest = rest - q_forced @ (q_forced.T @ rest)
    perm, diag = pivoted_order(rest)
    rank = int(np.sum(diag > rtol))  # columns have unit norm before projection
    kept = [live[j] for j in perm[:rank]]
    basis = [*forced.tolist(), *kept]
    for j in perm[rank:]:
        k = live[j]
        coef, *_ = np.linalg.lstsq(scaled[:, basis], scaled[:, k], rcond=None)
        partners = tuple(names[basis[i]] for i in np.argsort(-np.abs(coef))[:3])
        dropped[k] = Held(HoldCause.COMBINATION, partners)
    base = np.sort(np.array(basis, int))
    singular = np.linalg.svd(jac[:, base] / np.linalg.norm(jac[:, base], axis=0), compute_uv=False)
    return Identifiability(base, dropped, float(singular[0] / singular[-1]))
