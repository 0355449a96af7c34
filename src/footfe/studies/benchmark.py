"""Helpers of the scenario benchmarks (``benchmarks/forefoot_*.py``): peak memory, a
same-process baseline (one assembly + factorisation of the undeformed tangent, the unit
cost of a Newton iteration) and the phantom mesh for the benchmark arguments."""

from __future__ import annotations

import resource
import time

import numpy as np


def peak_rss_mb() -> float:
    """Peak resident set size of this process, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def baseline_tangent_seconds(problem) -> float:
    """Baseline in the same process: one assembly of residual and tangent of the
    undeformed model plus one sparse factorisation of its free block (the unit cost of
    a Newton iteration)."""
    from footfe.solve import Solver

    solver = Solver(problem.field, problem.items, problem.boundaries, symmetric=problem.symmetric,
                    reduction=problem.reduction)

    t0 = time.perf_counter()
    dof0, dof1 = solver.partition(problem.boundaries)
    solver.assemble_vector()
    K = solver.assemble_matrix()
    solver.linear.factorize(K[dof1][:, dof1])
    solver.linear.solve(np.ones(len(dof1)))
    return time.perf_counter() - t0


def mesh_for(args):
    """The phantom mesh for parsed arguments with ``element_size`` (mm or None) and
    ``n_cells``, and the seconds it took."""
    from .scenarios import default_mesh

    t0 = time.perf_counter()
    mesh = default_mesh(element_size=args.element_size, n_cells=args.n_cells)
    return mesh, time.perf_counter() - t0


def growth_exponent(sizes, costs) -> float:
    """Exponent ``p`` of the least-squares fit ``cost = c * size**p`` (a straight line
    through ``log cost`` over ``log size``) of two or more positive measurements, e.g.
    the CPU seconds (s) of one scenario at several mesh sizes (cells or dofs).

    Example
    -------
    >>> round(growth_exponent([1e3, 1e4, 1e5], [2.0, 2.0 * 10**1.5, 2.0 * 10**3.0]), 12)
    1.5
    """
    n = np.asarray(sizes, dtype=float)
    t = np.asarray(costs, dtype=float)
    if n.shape != t.shape or n.size < 2:
        raise ValueError("growth_exponent needs two or more (size, cost) pairs")
    if np.any(n <= 0) or np.any(t <= 0) or np.unique(n).size < 2:
        raise ValueError("growth_exponent needs positive costs at two or more distinct positive sizes")
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])
