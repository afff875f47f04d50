"""Checks on a matrix before any native solver sees it.

A native factorisation (CHOLMOD, cholespy, SuperLU) must never receive a matrix it cannot take:
an empty matrix made cholespy free memory twice and abort the process (issue 10), a NaN makes
CHOLMOD return garbage, an unsymmetric matrix handed to a routine that reads one triangle gives
a silently wrong answer.  :func:`check_matrix` refuses each of these with an
:class:`~torsion.errors.InputError` that names the matrix and the row, and returns the matrix in
the one form the backends read (CSC, sorted indices, no duplicates, float64 or complex128).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InputError

__all__ = ["check_matrix", "lower_triangle", "hermitian_lower", "HERMITIAN_RTOL"]

#: relative asymmetry max|A − Aᴴ| / max|A| above which a matrix is not Hermitian
HERMITIAN_RTOL = 1e-12


def _as_sparse(A, what: str) -> sp.csc_matrix:
    if A is None:
        raise InputError(f"{what}: expected a matrix, got None")
    if not sp.issparse(A):
        try:
            A = np.asarray(A)
        except Exception:
            raise InputError(f"{what}: expected a numeric matrix, got {type(A).__name__}") from None
        if A.dtype == object or not (np.issubdtype(A.dtype, np.number) or A.dtype == bool):
            raise InputError(f"{what}: expected a numeric matrix, got dtype {A.dtype}")
        if A.ndim != 2:
            raise InputError(f"{what}: expected a 2-D matrix, got shape {A.shape}")
    elif not (np.issubdtype(A.dtype, np.number) or A.dtype == bool):
        raise InputError(f"{what}: expected a numeric matrix, got dtype {A.dtype}")
    dtype = np.complex128 if np.iscomplexobj(A) else np.float64
    A = sp.csc_matrix(A, dtype=dtype)
    A.sum_duplicates()                      # also sorts the indices
    return A


def check_matrix(A, what: str = "matrix", *, hermitian: bool = True, definite: bool = True) -> sp.csc_matrix:
    """``A`` as a canonical CSC matrix, or :class:`InputError` naming the first problem.

    Checked, in this order: a numeric 2-D matrix; square; at least one row; every stored entry
    finite (the first bad one is named by row and column); with ``hermitian``, symmetric (real)
    or Hermitian (complex) to ``HERMITIAN_RTOL`` relative to its largest entry; with
    ``definite``, a real, strictly positive diagonal (a zero or negative diagonal entry means
    the matrix is not positive definite: the row is named).
    """
    A = _as_sparse(A, what)
    n, m = A.shape
    if n != m:
        raise InputError(f"{what} must be square, got shape {A.shape}")
    if n == 0:
        raise InputError(f"{what} is empty (0 × 0)")
    data = A.data
    bad = ~np.isfinite(data)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        col = int(np.searchsorted(A.indptr, k, side="right") - 1)
        raise InputError(f"{what} has a NaN or infinite entry at row {int(A.indices[k])}, column {col}")
    if hermitian:
        scale = float(np.abs(data).max()) if data.size else 0.0
        D = A - A.conj().T
        if D.nnz:
            worst = float(np.abs(D.data).max())
            if worst > HERMITIAN_RTOL * scale:
                D = D.tocoo()
                k = int(np.argmax(np.abs(D.data)))
                kind = "Hermitian" if np.iscomplexobj(data) else "symmetric"
                raise InputError(f"{what} is not {kind}: entry ({int(D.row[k])}, {int(D.col[k])}) differs from "
                                 f"its mirror by {worst:.3g} (largest entry {scale:.3g})")
    if definite:
        d = A.diagonal()
        if np.iscomplexobj(d):
            dim = np.abs(d.imag)
            if np.any(dim > HERMITIAN_RTOL * max(float(np.abs(d).max()), 1e-300)):
                i = int(np.argmax(dim))
                raise InputError(f"{what} has a complex diagonal entry at row {i}: not Hermitian")
            d = d.real
        nonpos = d <= 0
        if nonpos.any():
            i = int(np.flatnonzero(nonpos)[0])
            word = "zero" if d[i] == 0 else "negative"
            raise InputError(f"{what} has a {word} diagonal entry at row {i} ({d[i]:.3g}): not positive "
                             f"definite ({int(nonpos.sum())} such rows)")
    return A


def lower_triangle(A: sp.csc_matrix) -> sp.csc_matrix:
    """The lower triangle (diagonal included) of a canonical CSC matrix, sorted, with every
    diagonal entry stored (CHOLMOD and cholespy read only this triangle)."""
    n = A.shape[0]
    # the entries with row ≥ column, column by column (no COO round trip: sp.tril's conversion
    # and re-sort took ~2/3 of this at 82k rows); the same arrays as sp.tril(A, format="csc")
    A = sp.csc_matrix(A)
    col = np.repeat(np.arange(n, dtype=A.indices.dtype), np.diff(A.indptr))
    keep = A.indices >= col
    indptr = np.zeros(n + 1, A.indptr.dtype)
    np.cumsum(np.bincount(col[keep], minlength=n), out=indptr[1:])
    Lo = sp.csc_matrix((A.data[keep], A.indices[keep], indptr), shape=A.shape)
    if Lo.nnz == 0 or np.count_nonzero(Lo.indices == np.repeat(np.arange(n), np.diff(Lo.indptr))) < n:
        Lo = (Lo + sp.diags(np.zeros(n, Lo.dtype), format="csc")).tocsc()
        # scipy drops explicit zeros it creates: store the diagonal structurally
        Lo = _with_full_diagonal(Lo)
    Lo.sort_indices()
    return Lo


def hermitian_lower(L) -> sp.csc_matrix:
    """The lower triangle (CSC, sorted, every diagonal entry stored) of a matrix that is Hermitian
    by construction, read off its CSR arrays: those arrays, taken as CSC, are the matrix Lᵀ =
    conj(L), so column c of the lower triangle is row c of L from the diagonal on, conjugated
    (L_rc = conj(L_cr)) — bit for bit what :func:`check_matrix` then :func:`lower_triangle` give,
    without the CSR → CSC conversion and the re-sort (not checked: finiteness is checked by the
    factorisation, symmetry is the caller's construction)."""
    L = sp.csr_matrix(L)
    if L.shape[0] != L.shape[1]:
        raise InputError(f"expected a square matrix, got shape {L.shape}")
    if not L.has_canonical_format:
        L = L.copy()
        L.sum_duplicates()
    dtype = np.complex128 if np.iscomplexobj(L.data) else np.float64
    T = sp.csc_matrix((L.data.astype(dtype, copy=False), L.indices, L.indptr), shape=L.shape, copy=False)
    T.has_sorted_indices = True
    Lo = lower_triangle(T)
    if dtype == np.complex128:
        Lo.data = np.conj(Lo.data)
    return Lo


def _with_full_diagonal(Lo: sp.csc_matrix) -> sp.csc_matrix:
    n = Lo.shape[0]
    coo = Lo.tocoo()
    has = np.zeros(n, bool)
    has[coo.row[coo.row == coo.col]] = True
    miss = np.flatnonzero(~has)
    rows = np.concatenate([coo.row, miss])
    cols = np.concatenate([coo.col, miss])
    vals = np.concatenate([coo.data, np.zeros(miss.size, Lo.dtype)])
    out = sp.csc_matrix((vals, (rows, cols)), shape=Lo.shape)
    out.sort_indices()
    return out
