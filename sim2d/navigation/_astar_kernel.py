"""Numba A* on an 8-connected grid (trusts its inputs; see :mod:`sim2d.navigation.astar`)."""

from __future__ import annotations

import heapq

import numpy as np
from numba import njit

__all__ = ["astar_grid", "dijkstra_grid"]


@njit(cache=True)
def astar_grid(
    cell_cost: np.ndarray, start: int, goal: int, res: float, heuristic_weight: float
) -> tuple[np.ndarray, float, int]:  # pragma: no cover - compiled
    """Shortest path on 8-connected cells.

    ``cell_cost`` (rows, cols): multiplier (>= 1) of the step length for entering a
    cell, ``inf`` if blocked. Edge weight = step length (res or res*sqrt 2) times
    the entered cell's multiplier. Returns (flat cell indices start..goal or empty,
    cost, expanded).
    """
    rows, cols = cell_cost.shape
    n = rows * cols
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    gr, gc = goal // cols, goal % cols
    dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    step = np.array([1.4142135623730951, 1.0, 1.4142135623730951, 1.0, 1.0,
                     1.4142135623730951, 1.0, 1.4142135623730951]) * res
    g[start] = 0.0
    heap = [(0.0, np.int64(start))]
    expanded = 0
    while len(heap) > 0:
        _, idx = heapq.heappop(heap)
        if closed[idx]:
            continue
        closed[idx] = True
        expanded += 1
        if idx == goal:
            break
        r, c = idx // cols, idx % cols
        for k in range(8):
            nr, nc = r + dr[k], c + dc[k]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            m = cell_cost[nr, nc]
            if not np.isfinite(m):
                continue
            nidx = nr * cols + nc
            if closed[nidx]:
                continue
            ng = g[idx] + step[k] * m
            if ng < g[nidx]:
                g[nidx] = ng
                parent[nidx] = idx
                ddr, ddc = abs(nr - gr), abs(nc - gc)
                h = res * (max(ddr, ddc) + 0.41421356237309515 * min(ddr, ddc))
                heapq.heappush(heap, (ng + heuristic_weight * h, np.int64(nidx)))
    if not closed[goal]:
        return np.empty(0, dtype=np.int64), np.inf, expanded
    path = [goal]
    while path[-1] != start:
        path.append(parent[path[-1]])
    out = np.empty(len(path), dtype=np.int64)
    for k in range(len(path)):
        out[k] = path[len(path) - 1 - k]
    return out, g[goal], expanded


@njit(cache=True)
def dijkstra_grid(cell_cost: np.ndarray, start: int, res: float,
                  max_cost: float) -> np.ndarray:  # pragma: no cover - compiled
    """Cost of the cheapest path from ``start`` to every cell (the edge weights of
    :func:`astar_grid`), ``inf`` where unreachable or beyond ``max_cost``; (rows, cols)."""
    rows, cols = cell_cost.shape
    n = rows * cols
    g = np.full(n, np.inf)
    closed = np.zeros(n, dtype=np.bool_)
    dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    step = np.array([1.4142135623730951, 1.0, 1.4142135623730951, 1.0, 1.0,
                     1.4142135623730951, 1.0, 1.4142135623730951]) * res
    g[start] = 0.0
    heap = [(0.0, np.int64(start))]
    while len(heap) > 0:
        d, idx = heapq.heappop(heap)
        if closed[idx]:
            continue
        closed[idx] = True
        if d > max_cost:
            g[idx] = np.inf
            continue
        r, c = idx // cols, idx % cols
        for k in range(8):
            nr, nc = r + dr[k], c + dc[k]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            m = cell_cost[nr, nc]
            if not np.isfinite(m):
                continue
            nidx = nr * cols + nc
            if closed[nidx]:
                continue
            ng = d + step[k] * m
            if ng < g[nidx]:
                g[nidx] = ng
                heapq.heappush(heap, (ng, np.int64(nidx)))
    for i in range(n):
        if not closed[i]:
            g[i] = np.inf
    return g.reshape(rows, cols)
