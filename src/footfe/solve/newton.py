"""One load increment: Newton, modified Newton or BFGS iterations (units mm, N).

:class:`NewtonSolver` adds to the :class:`~footfe.solve.assembly.Assembler` the solution
of one increment: the predictor (linear extrapolation of the last increment), the
iterations with a backtracking line search, the convergence checks of
:mod:`footfe.solve.stepping` and the factorization bookkeeping (one symbolic analysis
of a pattern seeded with the items' possible couplings, factorization reuse, BFGS
inverse updates). An increment that cannot converge raises
:class:`~footfe.solve.assembly.Diverged`; the stepping cuts it back.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .assembly import Assembler, Diverged, as_matrix, dot, norm

__all__ = ["NewtonSolver"]


def structural_pattern(items, ndof: int, npoints: int, dim: int):
    """Pattern (csr of ones, ``(ndof, ndof)``) of every coupling the cells of the solid
    bodies among ``items`` (FElupe ``SolidBody`` / ``SolidBodyNearlyIncompressible`` on
    the global point numbering, ``npoints``) create between the ``dim`` dofs of their
    nodes (the first ``npoints * dim`` of the system); None without bodies."""
    import felupe as fem

    cells = [np.asarray(it.field[0].region.mesh.cells) for it in items
             if isinstance(it, (fem.SolidBody, fem.SolidBodyNearlyIncompressible))]
    if not cells:
        return None
    offsets = np.cumsum([0] + [len(c) for c in cells])
    rows = np.concatenate([np.repeat(np.arange(len(c)) + o, c.shape[1]) for c, o in zip(cells, offsets)])
    cols = np.concatenate([c.ravel() for c in cells])
    # cell-node incidence C: C^T C couples every two nodes of a cell
    C = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(offsets[-1], npoints))
    N = (C.T @ C).tocsr()
    N.data[:] = 1.0
    P = sp.kron(N, np.ones((dim, dim)), format="csr")
    P.resize((ndof, ndof))
    return P


class NewtonSolver(Assembler):
    """Increment solver; configured and driven by :class:`footfe.solve.Solver` (which
    sets the options documented there: ``linear``, ``method``, tolerances, ``max_iter``,
    ``max_updates``, ``line_search``, reuse options, ``check``).

    ``fresh_tangent``: set True by a caller that has just assembled ``self.K`` and
    factorized its free block at the current state and partition; the next increment
    then starts from that factorization (without a predictor) instead of repeating it."""

    fresh_tangent = False
    #: re-selections of the items' per-increment choices (contact triangles, see
    #: ``reselect()`` of :class:`~footfe.solve.items.NodeToSurfaceContact`) allowed in one
    #: increment before it is given up as not settling (the stepping cuts it back)
    max_reselections = 8
    #: whether ``max_step`` applies to the next increment (the stepping clears it after a
    #: step's first converged increment when ``cap_first_increment_only`` is set)
    capping = True

    def _increment(self, boundaries, predictor=None, accept: float | None = None, search_first: bool = False) -> dict:
        """Solve one increment to the boundaries' and items' current values from the
        current state (``predictor``: a trial change of the unknowns). ``accept`` (N): an
        intermediate state, not a result, e.g. a probe of the path: converged once the
        free residual norm is at most ``accept`` (or by the usual criteria, whichever
        comes first). ``search_first``: an inadmissible first full step is searched also
        where the increment moves prescribed dofs (see the first-iteration branch)."""
        import felupe as fem

        x = self.values()
        x_target = fem.dof.apply(self.field, boundaries)
        dof0, dof1 = self.dof0, self.dof1
        residuals = self._residuals = []  # kept for the history of a failed increment
        predicted, r = False, None
        if predictor is not None:
            x, r, predicted = self._predict(x, x_target, predictor)
        if r is None:
            self.set_values(x)
            r = self.assemble_vector()
        du0 = x_target[dof0] - x[dof0]
        reuse = (
            self.reuse_factorization
            and self.method != "newton"
            and self._factor_key is not None
            and np.array_equal(self._factor_key, self.dof1)
            and self._last_iterations is not None
            and self._last_iterations <= self.reuse_max_iterations
            and self.K is not None
        )
        if self.fresh_tangent and not predicted:
            # the caller factorized the tangent at this very state and partition
            K = self.K
        elif reuse:
            # keep the factorization (and the tangent for the predictor) of an earlier
            # increment: the previous increment converged fast enough with it
            K = self.K
        else:
            K = self.assemble_matrix()
            self._factorize(K[dof1][:, dof1])
        self.fresh_tangent = False
        # linearized out-of-balance of the free dofs including the prescribed increment
        g = r[dof1] + (K[dof1][:, dof0] @ du0 if du0.size else 0.0)
        fref0 = max(float(norm(g)), self.atol_force)
        # an increment that starts in balance (a warm start at its own equilibrium) has an
        # initial energy at round-off: the relative energy test could then never pass
        # while the force test does, so the force test alone decides
        start_balanced = float(norm(g)) <= self.rtol_force * max(float(norm(r[dof0])) if dof0.size else 0.0, fref0)
        energy0 = None
        pairs: list = []
        stalled = False
        skip_pair = False
        prev_norm = np.inf
        reselections = 0
        reselected = False
        for it in range(1, self.max_iter + 1):
            du1 = self._apply_inverse(pairs, -g)
            if not np.all(np.isfinite(du1)):
                raise Diverged("non-finite solution of the linear system")
            if self.max_step is not None and self.capping:
                du1 = self._limit_step(du1, self.max_step)
            energy = abs(dot(du1, g))
            if energy0 is None:
                energy0 = max(energy, 1e-300)
            if it == 1:
                # the prescribed dofs reach their targets in the first iteration; a search
                # of this step shortens the free part only, from the state with them there
                x = x.copy()
                x[dof0] = x_target[dof0]
            x_old = x
            x = x_old.copy()
            x[dof1] += du1
            r, reason = self._trial(x)
            rnorm = float(norm(r[dof1])) if r is not None else np.inf
            # In the first iteration there is no residual of this increment to compare
            # with: only an inadmissible full step (an inverted element, a failed check)
            # of a load-driven increment is searched. Where the increment moves prescribed
            # dofs it is searched only on request (``search_first``: the plate's travel
            # probes, whose loosely converged predecessor leaves an out-of-balance on the
            # soft fat); everywhere it took the 40k barefoot gait instant from 58 to 100
            # Newton iterations (docs/solve.md, sessions 8 and 9).
            if self.line_search and (not self._descends(r, rnorm, prev_norm) if it > 1
                                     else (r is None and (search_first or not np.any(du0)))):
                # the full step raised the residual (or inverted an element): backtrack
                alpha, r, rnorm, reason = self._line_search(x_old, du1, g, r, rnorm, reason, prev_norm)
                du1 = alpha * du1
                x = x_old.copy()
                x[dof1] += du1
            if r is None:
                raise Diverged(reason)
            g_new = r[dof1]
            rnorm = float(norm(g_new))
            fref = max(float(norm(r[dof0])) if dof0.size else 0.0, fref0)
            residuals.append(rnorm)
            ok_force = rnorm <= max(self.rtol_force * fref, self.atol_force, accept or 0.0)
            ok_energy = (
                (accept is not None and rnorm <= accept)
                or self.rtol_energy is None
                or start_balanced
                or abs(dot(du1, g_new)) <= self.rtol_energy * energy0
                or rnorm <= 1e-3 * self.rtol_force * fref
            )
            if ok_force and ok_energy:
                # Items with internal fields updated from a linearization (FElupe's
                # mean-dilatation body: Jbar = (v + h.du) / V) are consistent only once
                # re-evaluated at an unchanged u. Re-assemble and re-check before
                # accepting, so a step that happened to balance the free dofs with a
                # stale internal pressure is never accepted. Items that fix a choice for
                # the increment (a contact's triangles and eligible slaves) re-choose it
                # here: where that changes a force, the re-check is made with the new
                # choice and Newton goes on in the same increment if it fails.
                reselected = self._reselect()
                r = self.assemble_vector()
                g_new = r[dof1]
                rnorm = float(norm(g_new))
                fref = max(float(norm(r[dof0])) if dof0.size else 0.0, fref0)
                residuals[-1] = rnorm
                ok = rnorm <= max(self.rtol_force * fref, self.atol_force, accept or 0.0)
                if reselected and not ok:
                    # only a new choice that breaks the balance counts (and costs iterations)
                    reselections += 1
                    self.timings["reselections"] = self.timings.get("reselections", 0) + 1
                reselected = reselected and not ok
                if ok:
                    self._last_iterations = it
                    return {"iterations": it, "residuals": residuals, "reused_factorization": reuse,
                            "extrapolated": predicted}
            if reselected and reselections >= self.max_reselections:
                raise Diverged(f"the contact selection did not settle in {reselections} re-selections "
                               f"(|r| = {rnorm:.3e} N)")
            if rnorm > 1e8 * fref:
                raise Diverged(f"residual exploded ({rnorm:.3e} N)")
            if self.stall_iterations and self._stalled(residuals):
                raise Diverged(f"stalled: no lower residual in {self.stall_iterations} iterations "
                               f"(best |r| = {min(residuals):.3e} N)")
            if self.method == "newton":
                refactor = True
            elif self.method == "modified":
                refactor = rnorm > 0.9 * prev_norm
            else:  # bfgs: on a first stall restart the updates, on a second refactorize
                refactor = len(pairs) >= self.max_updates or (rnorm > prev_norm and stalled)
                if rnorm > prev_norm and not refactor:
                    stalled = True
                    pairs = []
                    skip_pair = True  # the stalled step's secant is not used
            if refactor or reselected:
                reselected = False
                K = self.assemble_matrix()
                self._factorize(K[dof1][:, dof1])
                pairs = []
                stalled = skip_pair = False
            elif self.method == "bfgs" and it > 1 and skip_pair:
                skip_pair = False
            elif self.method == "bfgs" and it > 1:
                # the first step also moved the prescribed dofs: its secant pair would
                # mix that (linearized) change into y, so pairs start at iteration 2
                y = g_new - g
                sy = dot(du1, y)
                if sy > 1e-12 * float(norm(du1) * norm(y)):
                    pairs.append((du1, y, 1.0 / sy))
            g = g_new
            prev_norm = rnorm
        raise Diverged(f"no convergence in {self.max_iter} iterations (last |r| = {residuals[-1]:.3e} N)")

    def _reselect(self) -> bool:
        """Ask every item with a ``reselect()`` hook whether its per-increment choice is
        still valid at the current state (it re-chooses where not); True if any changed."""
        changed = False
        for item in self.items:
            hook = getattr(item, "reselect", None)
            if hook is not None:
                item.field.link(self.field)
                changed = hook() or changed
        return changed

    def _stalled(self, residuals) -> bool:
        """Whether the last ``stall_iterations`` residual norms all stayed above the best
        one before them: on the foam mat Newton can cycle (|r| ~ 0.4 N repeating every 3
        iterations, a contact switching at the footprint's rim), and a cutback then costs
        less than running on to ``max_iter``."""
        n = self.stall_iterations
        return len(residuals) > n and min(residuals[-n:]) >= min(residuals[:-n])

    def _limit_step(self, du1, cap):
        """Shorten a Newton step that moves some node farther than ``cap`` (mm) as a whole:
        far from the solution a soft support (foam) lets single nodes of the linearization
        run off by tens of mm and invert elements (measured on the nodes: eliminated bones
        count through their joint angles)."""
        big = self.largest_move(du1)
        if big <= cap:
            return du1
        self.timings["step_limited"] = self.timings.get("step_limited", 0) + 1
        return du1 * (cap / big)

    def _predict(self, x, x_target, dx):
        """Linear extrapolation of the last converged increment (``dx`` on the free
        dofs, as Abaqus' default ``EXTRAPOLATION=LINEAR``): the predicted state, with the
        prescribed dofs at their targets, is kept if it is admissible (no inverted
        element, no ``check`` failure). Its residual is not compared with the
        unextrapolated start: with stiff penalties a better guess often has the larger
        residual norm (what it saves is measured in docs/solve.md). Returns
        ``(x, r, accepted)``."""
        xp = x.copy()
        xp[self.dof0] = x_target[self.dof0]
        xp[self.dof1] += dx[self.dof1]
        rp, _ = self._trial(xp)
        if rp is None:
            return x, None, False
        if self.extrapolate == "descent" and np.array_equal(x[self.dof0], x_target[self.dof0]):
            # a load-driven increment: keep the guess only where it lowers the free
            # residual of the start (on a softening foam the extrapolated sinking starts
            # far from balance: 2,000 N against 40-60 N unextrapolated, docs/model.md)
            r0, _ = self._trial(x)
            if r0 is not None and float(norm(r0[self.dof1])) <= float(norm(rp[self.dof1])):
                self.timings["extrapolation_rejected"] = self.timings.get("extrapolation_rejected", 0) + 1
                return x, r0, False
            self._trial(xp)  # items keep the state of their last evaluation
        self.timings["extrapolated"] = self.timings.get("extrapolated", 0) + 1
        return xp, rp, True

    def _trial(self, x):
        """Residual at the trial state ``x``: ``(r, None)``, or ``(None, reason)`` when the
        state is inadmissible (user ``check``, inverted element)."""
        self.set_values(x)
        if self.check is not None:
            reason = self.check(self)
            if reason:
                return None, reason
        try:
            return self.assemble_vector(), None
        except FloatingPointError as exc:
            return None, str(exc)

    def _descends(self, r, n, prev_norm) -> bool:
        """Whether the trial point ``r`` (None: inadmissible) with free residual norm ``n``
        is taken without a line search: a residual norm below ``prev_norm``, the norm
        before the step."""
        return r is not None and n < prev_norm

    def _line_search(self, x_old, du, g0, r1, n1, reason1, prev_norm):
        """Backtracking along ``du`` from ``x_old`` when the full Newton step did not lower
        the residual norm ``prev_norm``: step lengths from the root of the directional
        residual ``s(a) = du . r(x_old + a du)`` (linear interpolation between the last two
        points, as Abaqus' and FEBio's line searches), kept within [0.1, 0.9] of the last
        one; at most ``line_search`` trials. Returns ``(alpha, r, |r|, reason)`` of the
        best admissible point (alpha = 1: the full step). Frictional contact needs it:
        a sliding node's tangent has no stiffness along its slip direction, so Newton's
        full step overshoots and the slip direction flips every iteration (a 2-cycle)."""
        dof1 = self.dof1
        s0 = dot(du, g0)
        best = (1.0, r1, n1, reason1)
        last = 1.0
        a_prev, s_prev = 1.0, (dot(du, r1[dof1]) if r1 is not None else np.inf)
        for _ in range(int(self.line_search)):
            if s0 < 0 < s_prev < np.inf:
                a = a_prev * s0 / (s0 - s_prev)
            else:
                a = 0.5 * a_prev
            a = min(max(a, 0.1 * a_prev), 0.9 * a_prev)
            x = x_old.copy()
            x[dof1] += a * du
            r, reason = self._trial(x)
            n = float(norm(r[dof1])) if r is not None else np.inf
            last = a
            if n < best[2]:
                best = (a, r, n, reason)
            if self._descends(r, n, prev_norm):
                break
            a_prev, s_prev = a, (dot(du, r[dof1]) if r is not None else np.inf)
        self.timings["line_searches"] = self.timings.get("line_searches", 0) + 1
        if best[0] != last:
            # items keep the trial state of their last evaluation: re-evaluate the best
            x = x_old.copy()
            x[dof1] += best[0] * du
            r, reason = self._trial(x)
            best = (best[0], r, float(norm(r[dof1])) if r is not None else np.inf, reason)
        return best

    def _seed_pattern(self):
        """Union of the mesh's structural pattern (every dof pair of nodes sharing a
        cell: entries that are exactly zero in the first tangent, e.g. on a regular
        undeformed mesh, become non-zero later) and the items' ``sparsity()`` patterns
        (the couplings an item may add later, contact candidates): csr, full system, all
        analysed up front; with a reduction, the pattern of the reduced system."""
        P = structural_pattern(self.items, self.ndof, *self.field[0].values.shape)
        for item in self.items:
            f = getattr(item, "sparsity", None)
            if f is None:
                continue
            item.field.link(self.field)
            Pi = abs(as_matrix(f(), self.ndof))
            P = Pi if P is None else P + Pi
        if P is not None and self.reduction is not None:
            P = self.reduction.reduce_pattern(P)
        return P

    def _factorize(self, K11) -> None:
        if self._seed_key is None or not np.array_equal(self._seed_key, self.dof1):
            P = self._seed_pattern()
            if P is not None:
                self.linear.seed = abs(P)[self.dof1][:, self.dof1] + abs(K11)
            self._seed_key = self.dof1.copy()
        self._factor_key = self.dof1.copy()
        d = K11.diagonal()
        if np.any(d == 0):
            raise ValueError(
                f"{int(np.sum(d == 0))} free degrees of freedom have no stiffness (nodes not in any "
                "body and not constrained, e.g. rigid-bone nodes without their constraint)"
            )
        self.linear.factorize(K11)

    def _apply_inverse(self, pairs, v) -> np.ndarray:
        """BFGS inverse (Matthies & Strang 1979; L-BFGS two-loop form) around the
        factorized K0: ``H v`` with pairs (s = du, y = change of residual, 1 / s.y)."""
        q = np.array(v, dtype=float)
        alphas = []
        for s, y, rho in reversed(pairs):
            a = rho * dot(s, q)
            alphas.append(a)
            q -= a * y
        z = self.linear.solve(q)
        for (s, y, rho), a in zip(pairs, reversed(alphas)):
            z += (a - rho * dot(y, z)) * s
        return z

