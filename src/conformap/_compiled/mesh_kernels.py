"""The compiled kernels of the checks' and the orderings' combinatorics (plain Python here; numba
compiles them with the others, :mod:`conformap._compiled.kernels`): O(size) where numpy sorts."""

from __future__ import annotations

import numpy as np

#: The shifts and masks that spread 21 bits to every third bit (bit ``i`` to bit ``3 i``): the Z-curve
#: codes of :func:`conformap.mesh.ordering.morton_codes` and of :func:`corner_sum_codes`.
MORTON_SPREAD = (
    (32, 0x1F00000000FFFF),
    (16, 0x1F0000FF0000FF),
    (8, 0x100F00F00F00F00F),
    (4, 0x10C30C30C30C30C3),
    (2, 0x1249249249249249),
)

# The checks' topology: sorting by counting and components by union-find, O(size) where numpy and
# scipy sort (np.unique, lexsort, argsort) or search a graph (connected_components).


def counting_order(keys, nkeys, order, out):
    """``order`` stably sorted by ``keys[order]`` (integers in ``[0, nkeys)``), into ``out``."""
    start = np.zeros(nkeys + 1, dtype=np.int64)
    for i in range(order.shape[0]):
        start[keys[order[i]] + 1] += 1
    for k in range(nkeys):
        start[k + 1] += start[k]
    for i in range(order.shape[0]):
        k = keys[order[i]]
        out[start[k]] = order[i]
        start[k] += 1


def runs(lo, hi, order, he_edge, E, count):
    """The distinct pairs ``(lo, hi)`` in ``order`` (sorted by them): each entry's pair number into
    ``he_edge``, the pairs into ``E`` and their multiplicities into ``count``; returns how many."""
    k = -1
    for p in range(order.shape[0]):
        h = order[p]
        if k < 0 or lo[h] != E[k, 0] or hi[h] != E[k, 1]:
            k += 1
            E[k, 0], E[k, 1], count[k] = lo[h], hi[h], 0
        he_edge[h] = k
        count[k] += 1
    return k + 1


def first_of_runs(rows, order, first_of):
    """For each row of ``rows`` (m, 3), the first in ``order`` (sorted by the rows) of its equal rows."""
    g = order[0]
    for p in range(order.shape[0]):
        f = order[p]
        if rows[f, 0] != rows[g, 0] or rows[f, 1] != rows[g, 1] or rows[f, 2] != rows[g, 2]:
            g = f
        first_of[f] = g


def component_roots(a, b, parent):
    """Union-find over the links ``a[i] - b[i]``: ``parent`` (set to ``arange`` by the caller) ends
    as each node's root, the smallest node of its component."""
    for i in range(a.shape[0]):
        x, y = a[i], b[i]
        while parent[x] != x:  # (path halving)
            parent[x] = parent[parent[x]]
            x = parent[x]
        while parent[y] != y:
            parent[y] = parent[parent[y]]
            y = parent[y]
        if x < y:
            parent[y] = x
        elif y < x:
            parent[x] = y
    for i in range(parent.shape[0]):  # (a root is below its nodes: one pass from the start finishes)
        parent[i] = parent[parent[i]]


def both_ways(u, v, start, adj):
    """The graph of the edges ``u[i] - v[i]`` both ways: ``adj[start[w]:start[w + 1]]`` are ``w``'s
    neighbours (``start``, zeros of length n + 1, and ``adj``, of length ``2 len(u)``, filled here)."""
    n = start.shape[0] - 1
    for i in range(u.shape[0]):
        start[u[i] + 1] += 1
        start[v[i] + 1] += 1
    for k in range(n):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    for i in range(u.shape[0]):
        adj[fill[u[i]]] = v[i]
        fill[u[i]] += 1
        adj[fill[v[i]]] = u[i]
        fill[v[i]] += 1


def nested_dissection(X, start, adj, leaf, perm):  # noqa: C901 (a compiled kernel has no helpers to share)
    """:func:`conformap.mesh.ordering.geometric_nested_dissection` part by part (the same cuts and the
    same order) on the graph of :func:`both_ways`; ``perm`` (set to ``arange`` by the caller) ends
    as the elimination order."""
    n = X.shape[0]
    stamp = np.full(n, -1, dtype=np.int64)
    side = np.zeros(n, dtype=np.int8)
    tmp = np.empty(n, dtype=np.int64)
    stack_lo = np.empty(n + 1, dtype=np.int64)
    stack_hi = np.empty(n + 1, dtype=np.int64)
    stack_lo[0], stack_hi[0], top, part = 0, n, 1, 0
    while top > 0:
        top -= 1
        lo, hi = stack_lo[top], stack_hi[top]
        if hi - lo <= leaf:
            continue
        low = X[perm[lo]].copy()
        high = X[perm[lo]].copy()
        for k in range(lo + 1, hi):
            v = perm[k]
            for d in range(3):
                low[d] = min(low[d], X[v, d])
                high[d] = max(high[d], X[v, d])
        axis = np.argmax(high - low)  # (the first of equal extents, as numpy's)
        mid = 0.5 * (low[axis] + high[axis])
        part += 1
        for k in range(lo, hi):
            v = perm[k]
            stamp[v] = part
            side[v] = 1 if X[v, axis] >= mid else 0
        for k in range(lo, hi):  # the separator: right-hand vertices with a left-hand neighbour
            v = perm[k]
            if side[v] == 1:
                for p in range(start[v], start[v + 1]):
                    u = adj[p]
                    if stamp[u] == part and side[u] == 0:
                        side[v] = 2
                        break
        count = np.zeros(3, dtype=np.int64)
        for k in range(lo, hi):
            count[side[perm[k]]] += 1
        at = np.array([lo, lo + count[0], lo + count[0] + count[1]])
        for k in range(lo, hi):
            v = perm[k]
            tmp[at[side[v]]] = v
            at[side[v]] += 1
        for k in range(lo, hi):
            perm[k] = tmp[k]
            stamp[tmp[k]] = -1 if k >= lo + count[0] + count[1] else part
        if count[0] > 0 and count[1] > 0:
            stack_lo[top], stack_hi[top] = lo, lo + count[0]
            stack_lo[top + 1], stack_hi[top + 1] = lo + count[0], lo + count[0] + count[1]
            top += 2


def corner_sum_codes(V, F, lo, factor, top, out):
    """:func:`conformap.mesh.ordering.morton_codes` of each face's corner sum ``V[F].sum(axis=1)`` (with
    ``lo`` (3,) and ``factor``, ``top`` as there), into ``out`` (m,) uint64: the face layout's keys.
    (All in uint64: numba turns uint64 and int64 mixed into float64.)"""
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        code = np.uint64(0)
        for k in range(3):
            q = min(max((V[i0, k] + V[i1, k] + V[i2, k] - lo[k]) * factor, 0.0), top)
            x = np.uint64(q) & np.uint64(0x1FFFFF)
            for shift, mask in MORTON_SPREAD:
                x = (x | (x << np.uint64(shift))) & np.uint64(mask)
            code |= x << np.uint64(k)
        out[f] = code


def first_use(F, seen, out):
    """The vertices in the order the faces ``F`` (m, 3) first use them, into ``out`` (n,) (``seen`` (n,)
    all False on entry); returns how many were used."""
    k = 0
    for f in range(F.shape[0]):
        for c in range(3):
            v = F[f, c]
            if not seen[v]:
                seen[v] = True
                out[k] = v
                k += 1
    return k
