"""Benchmark (an experiment, issue 20): CHOLMOD's AMD ordering of the face graph against a
geometric nested dissection from Morton codes — the fill, the flops and the analysis time.

Per mesh (its dual graph: one node per face, one edge per interior edge): CHOLMOD's symbolic
analysis with AMD, and with a nested-dissection ordering computed in NumPy — the face
barycentres' Morton codes (10 bits per axis, the longest axis first), each bisection's separator
the faces on the 1-side of the edges it cuts (the highest differing bit of the two codes), the
faces ordered by their code with the bits below their separator's node set (a separator after
both halves), deeper separators first.  Printed: nnz(L), Σ c_j² (the factorisation's
multiply-adds up to a constant), the analysis time (best of 3) and the ordering's own time.
The ordering was not adopted (docs/speed.md, "Optimal fields"): it pays on the icospheres only.

    python benchmarks/bench_orderings.py [--meshes ico6,spot.obj@loop2,genus5,ico7]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import harness  # noqa: E402


def _spread(v):
    """10 bits → every third bit (Morton interleave)."""
    v = v & 0x3ff
    v = (v | (v << 16)) & 0x30000ff
    v = (v | (v << 8)) & 0x300f00f
    v = (v | (v << 4)) & 0x30c30c3
    return (v | (v << 2)) & 0x9249249


def morton_dissection(P, a, b, bits: int = 10):
    """The nested-dissection permutation of the graph (a, b) on the points P (module docstring)."""
    import numpy as np
    lo, hi = P.min(axis=0), P.max(axis=0)
    q = np.minimum(((P - lo) * ((1 << bits) / float((hi - lo).max()))).astype(np.int64), (1 << bits) - 1)
    ax = np.argsort(-(hi - lo), kind="stable")
    code = (_spread(q[:, ax[0]]) << 2) | (_spread(q[:, ax[1]]) << 1) | _spread(q[:, ax[2]])
    nb = 3 * bits
    x = code[a] ^ code[b]
    cut = x != 0
    a, b, x = a[cut], b[cut], x[cut]
    hb = np.frexp(x.astype(np.float64))[1] - 1                 # the highest differing bit
    one = np.where((code[a] >> hb) & 1, a, b)                  # the endpoint on the 1-side
    sep = np.full(len(P), nb, np.int64)
    np.minimum.at(sep, one, nb - 1 - hb)                       # its shallowest separator level
    key = code | ((np.int64(1) << (nb - sep)) - 1)
    return np.argsort((key << 5) | (nb - sep), kind="stable")


def analyse(lib, a, b, n, perm=None):
    """(nnz(L), Σ c_j², best analysis time of 3) of the pattern (a, b) + diagonal."""
    import ctypes

    import numpy as np
    import scipy.sparse as sp

    from torsion.solvers import libcholmod
    A = sp.coo_matrix((np.ones(len(a)), (np.maximum(a, b), np.minimum(a, b))), shape=(n, n)).tocsc()
    A = (A + sp.eye(n, format="csc")).tocsc()
    A.sum_duplicates()
    A.sort_indices()
    ip, ix = np.ascontiguousarray(A.indptr, np.int64), np.ascontiguousarray(A.indices, np.int64)
    S = libcholmod.sparse_struct(ip, ix, None, n)
    best, cc = np.inf, None
    for _ in range(3):
        t = time.process_time()
        L = lib.analyze(S, libcholmod.CHOLMOD_SUPERNODAL, perm=None if perm is None else np.ascontiguousarray(perm))
        best = min(best, time.process_time() - t)
        f = libcholmod.FactorStruct.from_address(L)
        cc = np.ctypeslib.as_array((ctypes.c_int64 * n).from_address(f.ColCount)).astype(np.float64)
        lib.free_factor(L)
    return cc.sum(), float(np.dot(cc, cc)), best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="ico6,spot.obj@loop2,genus5,bumpy-cube.obj,camelhead.off,fertility.off,ico7")
    a = ap.parse_args(argv)
    import torsion
    from torsion.solvers import libcholmod
    lib = libcholmod.library()
    if lib is None:
        sys.exit(f"the CHOLMOD binding is not in use: {libcholmod.reason()}")
    print(f"face graphs, AMD vs Morton nested dissection (one thread; {harness.load_average()})")
    rows = []
    for name in a.meshes.split(","):
        mesh = torsion.Mesh(*harness.mesh_arrays(name))
        inner = ~mesh.is_boundary_edge
        fa, fb = mesh.edge_faces[inner, 0], mesh.edge_faces[inner, 1]
        l0, f0, t0 = analyse(lib, fa, fb, mesh.nF)
        t = time.process_time()
        perm = morton_dissection(mesh.face_barycenters, fa, fb)
        tnd = time.process_time() - t
        l1, f1, t1 = analyse(lib, fa, fb, mesh.nF, perm)
        rows.append([name, f"{mesh.nF:,}", f"{l0 / 1e6:.2f}", f"{f0 / 1e9:.3f}", f"{t0:.3f}", f"{l1 / 1e6:.2f}",
                     f"{f1 / 1e9:.3f}", f"{t1:.3f} + {tnd:.3f}", f"{f1 / f0:.2f}"])
        print("  " + " ".join(rows[-1]), flush=True)
    harness.print_table(["mesh", "faces", "AMD nnz(L) (M)", "AMD Σc² (G)", "AMD analysis (s)", "ND nnz(L) (M)",
                         "ND Σc² (G)", "ND analysis + ordering (s)", "ND ÷ AMD flops"], rows)


if __name__ == "__main__":
    main()
