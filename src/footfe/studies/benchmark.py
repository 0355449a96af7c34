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
