"""Rigid bones on revolute joints, as a FElupe item (units mm, N, rad, N mm).

The bones of the forefoot model are rigid. :class:`RigidChain` couples the nodes of
each bone to the pose of a kinematic chain::

    reference point (midfoot, translation t)
      -> tarsometatarsal revolute joint (axis through the MT base centre, angle q)
        -> metatarsal
          -> metatarsophalangeal revolute joint (axis through the MTH centre)
            -> fused phalanx group

The pose of a body is ``x = X + A (X - c) + v`` with ``A = R - I`` (``R`` the exact,
finite rotation of the body, a product of Rodrigues rotations of its joints), ``c`` the
pivot of its own joint and ``v`` the displacement of that pivot. Nothing is linearised
in the angles: the rotation of a node is exact for any joint angle.

Two ways to hold the bodies on their rigid motion ``y_i(t, q)``:

* elimination (``multiplier=None``, what :func:`footfe.analysis.compile` uses for
  ``Model.rigid_bones="eliminate"``): the item assembles nothing; a :class:`footfe.solve.reduction.RigidElimination`
  given to the solver places the nodes on ``y_i`` exactly and solves for ``(t, q)``
  (master-slave reduction, as Abaqus' and FEBio's rigid bodies);
* a penalty (``multiplier=k``), described next.

The coupling is a penalty ``Pi = k/2 sum_i |x_i - y_i(t, q)|^2`` between the nodes
``x_i`` and their rigid positions ``y_i``; its residual and its consistent tangent
(including the second derivatives of ``y`` in the joint angles, which carry the
geometric stiffness of moment-controlled joints) are assembled by hand. The unknowns
of the chain live on extra mesh points, as in FElupe's ``MultiPointConstraint``:

* ``refpoint``: the three translations ``t`` of the reference (midfoot) point,
* one point per joint: component 0 is the joint angle ``q`` (rad); components 1 and 2
  are unused and locked by the item.

A prescribed joint angle is a :class:`felupe.Boundary` on component 0 of its point;
its reaction is the joint moment. A moment-controlled joint is a
:class:`felupe.PointLoad` ``[M, 0, 0]`` on that point (angle free).

Why hand-written: FElupe's ``MultiPointConstraint`` couples one set of points to one
centre point with a free 3-D rotation vector; it has no joint axes, no chains (a phalanx
rotating about an axis carried by its metatarsal) and no joint moments about an axis.

For prescribed poses (scenario A) use :func:`rigid_displacements` with a Dirichlet
boundary instead, which keeps the bones exactly rigid.

Example
-------
A rigid bar hanging from a z-hinge at the origin, turned by a prescribed 20 degrees:

>>> import numpy as np, felupe as fem
>>> from footfe.model.joints import RevoluteJoint
>>> from footfe.solve.items import RigidChain
>>> cube = fem.Cube(n=2)
>>> pts = np.vstack([cube.points + 50, [[0, -10, 0], [0, -10, 1], [0, 0, 0], [0, 0, 0]]])
>>> mesh = fem.Mesh(pts, cube.cells, "hexahedron")
>>> field = fem.FieldContainer([fem.Field(fem.RegionHexahedron(mesh), dim=3)])
>>> solid = fem.SolidBody(fem.NeoHooke(mu=1, bulk=10), field)
>>> chain = RigidChain(field, {"bar": [8, 9]}, [RevoluteJoint("j", "bar", axis=(0, 0, 1))],
...                    refpoint=10, jointpoints=[11], multiplier=1e4)
>>> i = np.arange(mesh.npoints)
>>> bc = {"cube": fem.Boundary(field[0], mask=i < 8), "t": fem.Boundary(field[0], mask=i == 10),
...       "q": fem.Boundary(field[0], mask=i == 11, skip=(0, 1, 1), value=np.radians(20))}
>>> job = fem.Job([fem.Step([solid, chain], boundaries=bc)]).evaluate(verbose=0)
>>> tip = mesh.points[8] + field[0].values[8]
>>> np.round(tip, 6).tolist()
[3.420201, -9.396926, 0.0]
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix

from felupe.mechanics import Assemble, Results

from ...model.kinematics import rotation_minus_identity

__all__ = ["RigidChain"]


class RigidChain:
    """Rigid bodies on a chain of revolute joints below a translating reference point.

    A FElupe item (``field``, ``assemble``, ``results``, ``checkpoint``/``restore``).

    Parameters
    ----------
    field : felupe.FieldContainer
        Field container with the displacement field (mm) first.
    bodies : dict[str, (n,) int array]
        Node indices of each rigid body. A body that is no joint's child is carried by
        the reference point (translation only), e.g. the proximal cut face "midfoot".
    joints : sequence of RevoluteJoint
        Joints, one per jointed body; a joint's parent must be None or another body.
    refpoint : int
        Mesh point whose three displacement components are the reference translation.
    jointpoints : sequence of int
        One mesh point per joint; component 0 is the joint angle in rad.
    multiplier : float or None
        Penalty stiffness k (N/mm per node). Constraint violations are ``|f| / k``; pick
        it some 1e5-1e7 times the tissue's nodal stiffness (see :meth:`suggest_multiplier`).
        None: the chain is *eliminated* -- the item assembles nothing and a
        :class:`footfe.solve.reduction.RigidElimination` of it (given to the solver)
        makes the nodes follow the rigid motion exactly.

    Attributes
    ----------
    results.joint_moment : dict[str, float]
        Moment (N mm) the joint applies to its child subtree about the joint axis; the
        reaction of a prescribed angle, equal to the applied moment of a free one.
    results.joint_moment_vector : dict[str, (3,) array]
        Full moment (N mm) of the bone forces on the tissue of the subtree about the
        current pivot (the axial part plus the hinge's constraint moments).
    results.body_force, results.body_moment : dict
        Resultant force (N) the body exerts on its nodes, and its moment (N mm) about
        the current reference point.
    results.violation : float
        Largest ``|x_i - y_i|`` (mm) of the last evaluation.
    """

    def __init__(self, field, bodies, joints, refpoint, jointpoints, multiplier):
        self.field = field
        self.mesh = field.region.mesh
        npts = self.mesh.npoints
        self.refpoint = int(refpoint) % npts
        self.joints = list(joints)
        self.jointpoints = [int(p) % npts for p in jointpoints]
        if len(self.jointpoints) != len(self.joints):
            raise ValueError(
                f"RigidChain: {len(self.joints)} joints need as many jointpoints, got {len(self.jointpoints)}"
            )
        if multiplier is not None and not multiplier > 0:
            raise ValueError(f"RigidChain: multiplier must be > 0 or None, got {multiplier!r}")
        self.multiplier = None if multiplier is None else float(multiplier)
        self.bodies = {}
        seen = np.zeros(npts, dtype=bool)
        extra = {self.refpoint, *self.jointpoints}
        if len(extra) != 1 + len(self.jointpoints):
            raise ValueError("RigidChain: refpoint and jointpoints must be distinct points")
        for name, nodes in bodies.items():
            nodes = np.unique(np.asarray(nodes, dtype=np.int64))
            if nodes.size == 0:
                raise ValueError(f"RigidChain: body {name!r} has no nodes")
            if nodes.min() < 0 or nodes.max() >= npts:
                raise ValueError(f"RigidChain: body {name!r} references nodes outside the mesh")
            if np.any(seen[nodes]):
                raise ValueError(f"RigidChain: body {name!r} shares nodes with another body")
            if extra & set(nodes.tolist()):
                raise ValueError(f"RigidChain: body {name!r} contains the refpoint or a jointpoint")
            seen[nodes] = True
            self.bodies[name] = nodes
        names = [j.name for j in self.joints]
        if len(set(names)) != len(names):
            raise ValueError("RigidChain: joint names must be unique")
        self._joint_of = {}
        for i, j in enumerate(self.joints):
            if j.child not in self.bodies:
                raise ValueError(f"RigidChain: joint {j.name!r} turns unknown body {j.child!r}")
            if j.child in self._joint_of:
                raise ValueError(f"RigidChain: body {j.child!r} has two joints")
            if j.parent is not None and j.parent not in self.bodies:
                raise ValueError(f"RigidChain: joint {j.name!r} has unknown parent body {j.parent!r}")
            self._joint_of[j.child] = i
        # chains (root-first list of joint indices) per body, checked for cycles
        self._chain = {}
        for name in self.bodies:
            chain, body = [], name
            while body is not None and body in self._joint_of:
                ji = self._joint_of[body]
                if ji in chain:
                    raise ValueError(f"RigidChain: the joints form a cycle at body {body!r}")
                chain.insert(0, ji)
                body = self.joints[ji].parent
            self._chain[name] = chain
        # joints in topological order (parents first)
        self._order = sorted(range(len(self.joints)), key=lambda i: len(self._chain[self.joints[i].child]))
        # points carried only by this item (bone nodes outside solid cells, the extra
        # points) are active unknowns, not "points without cells" to be locked
        used = np.concatenate([*self.bodies.values(), sorted(extra)])
        pwc = getattr(self.mesh, "points_without_cells", None)
        if pwc is not None and len(pwc):
            self.mesh.points_without_cells = np.setdiff1d(pwc, used)
        self.results = Results(stress=False, elasticity=False)
        self.assemble = Assemble(vector=self._vector, matrix=self._matrix)
        self._pivot = np.array([j.pivot for j in self.joints]).reshape(-1, 3)
        self._axis = np.array([j.axis for j in self.joints]).reshape(-1, 3)

    # ------------------------------------------------------------------ kinematics
    def kinematics(self):
        """``(t, q, w, v, per_body)`` at the current field values: reference translation,
        joint angles, current joint axes and pivot displacements (one row per joint), and
        per body ``(nodes, gap, y, jac)`` -- the nodes, their distance ``u - u_rigid`` from
        the rigid motion (mm), their rigid positions ``y`` and per joint of the body's
        chain ``(joint index, dy/dq (n, 3), y - current pivot)``."""
        u = self.field[0].values
        t = u[self.refpoint].astype(float)
        q = np.array([u[p, 0] for p in self.jointpoints], dtype=float)
        nj = len(self.joints)
        A = np.zeros((nj, 3, 3))  # R - I of each child
        v = np.zeros((nj, 3))  # displacement of each pivot
        w = np.zeros((nj, 3))  # current axis
        for i in self._order:
            j = self.joints[i]
            if j.parent is None or j.parent not in self._joint_of:
                Ap, cp, vp = np.zeros((3, 3)), np.zeros(3), t
            else:
                k = self._joint_of[j.parent]
                Ap, cp, vp = A[k], self._pivot[k], v[k]
            P = self._pivot[i]
            v[i] = Ap @ (P - cp) + vp
            w[i] = (np.eye(3) + Ap) @ self._axis[i]
            Qm = rotation_minus_identity(self._axis[i], q[i])
            A[i] = Ap @ (np.eye(3) + Qm) + Qm
        X = self.mesh.points
        per_body = {}
        for name, nodes in self.bodies.items():
            if name in self._joint_of:
                i = self._joint_of[name]
                disp = (X[nodes] - self._pivot[i]) @ A[i].T + v[i]
            else:
                disp = np.broadcast_to(t, (len(nodes), 3))
            gap = u[nodes] - disp
            y = X[nodes] + disp
            jac = []  # (joint, dy/dq (n, 3), y - p)
            for ji in self._chain[name]:
                r = y - (self._pivot[ji] + v[ji])
                jac.append((ji, np.cross(w[ji], r), r))
            per_body[name] = (nodes, gap, y, jac)
        return t, q, w, v, per_body

    # ------------------------------------------------------------------ assembly
    def _dof(self):
        return self.field[0].indices.dof

    def _vector(self, field=None, parallel=False):
        if field is not None:
            self.field = field
        size = self.mesh.npoints * self.mesh.dim
        t, q, w, v, per_body = self.kinematics()
        self.results.joint_angle = {j.name: float(q[i]) for i, j in enumerate(self.joints)}
        self.results.violation = max((float(np.abs(gap).max()) for _, gap, _, _ in per_body.values()), default=0.0)
        if self.multiplier is None:
            # eliminated: the bodies' nodes are placed on their rigid motion by
            # RigidElimination, which also records the joint moments (record())
            self.results.force = coo_matrix((size, 1)).tocsr()
            return self.results.force
        k = self.multiplier
        dof = self._dof()
        u = self.field[0].values
        rows, vals, forces = [], [], {}
        rq = np.zeros(len(self.joints))
        rt = np.zeros(3)
        for name, (nodes, gap, y, jac) in per_body.items():
            f = k * gap  # residual at the nodes; the body pushes the nodes with -f
            rows.append(dof[nodes].ravel())
            vals.append(f.ravel())
            rt -= f.sum(axis=0)
            forces[name] = -f
        rq = self._record(t, per_body, forces)
        rows.append(dof[self.refpoint])
        vals.append(rt)
        for ji, p in enumerate(self.jointpoints):
            rows.append(dof[p])
            vals.append(np.array([rq[ji], k * u[p, 1], k * u[p, 2]]))
        rows = np.concatenate(rows)
        vals = np.concatenate(vals)
        self.results.force = coo_matrix((vals, (rows, np.zeros_like(rows))), shape=(size, 1)).tocsr()
        return self.results.force

    def _record(self, t, per_body, forces) -> np.ndarray:
        """Joint moments, body forces and moments from ``forces[name]`` (n, 3) N, the
        force each body exerts on its nodes; returns the axial joint moments."""
        rq = np.zeros(len(self.joints))
        jm_vec = {j.name: np.zeros(3) for j in self.joints}
        body_force, body_moment = {}, {}
        ref_now = self.mesh.points[self.refpoint] + t
        for name, (nodes, gap, y, jac) in per_body.items():
            F = forces[name]
            for ji, J, r in jac:
                rq[ji] += np.einsum("ai,ai->", F, J)
                jm_vec[self.joints[ji].name] += np.cross(r, F).sum(axis=0)
            body_force[name] = F.sum(axis=0)
            body_moment[name] = np.cross(y - ref_now, F).sum(axis=0)
        self.results.joint_moment = {j.name: float(rq[i]) for i, j in enumerate(self.joints)}
        self.results.joint_moment_vector = jm_vec
        self.results.body_force = body_force
        self.results.body_moment = body_moment
        return rq

    def record(self, residual) -> None:
        """Joint moments, body forces and moments (the ``results``) of an eliminated chain
        from the full residual ``residual`` (ndof, N) of the other items: at a bone's
        nodes it is the force the bone exerts on them (the tissue's reaction)."""
        t, _, _, _, per_body = self.kinematics()
        dof = self._dof()
        r = np.asarray(residual)
        self._record(t, per_body, {name: r[dof[nodes]] for name, (nodes, _, _, _) in per_body.items()})

    def _matrix(self, field=None, parallel=False):
        if field is not None:
            self.field = field
        size = self.mesh.npoints * self.mesh.dim
        if self.multiplier is None:  # eliminated: nothing to assemble
            self.results.stiffness = coo_matrix((size, size)).tocsr()
            return self.results.stiffness
        k = self.multiplier
        dof = self._dof()
        t, q, w, v, per_body = self.kinematics()
        nj = len(self.joints)
        R, C, V = [], [], []
        eye = np.eye(3)
        tdof = dof[self.refpoint]
        qdof = np.array([dof[p][0] for p in self.jointpoints], dtype=np.int64)
        Kqq = np.zeros((nj, nj))
        Ktq = np.zeros((3, nj))
        ntot = 0
        for name, (nodes, gap, y, jac) in per_body.items():
            n = len(nodes)
            ntot += n
            d = dof[nodes]  # (n, 3)
            # u-u (k I per node), u-t and t-u (-k I)
            R.append(d.ravel())
            C.append(d.ravel())
            V.append(np.full(3 * n, k))
            rr = np.broadcast_to(d[:, :, None], (n, 3, 3))
            cc = np.broadcast_to(tdof[None, None, :], (n, 3, 3))
            blk = np.broadcast_to(-k * eye, (n, 3, 3))
            R += [rr.ravel(), cc.ravel()]
            C += [cc.ravel(), rr.ravel()]
            V += [blk.ravel(), blk.ravel()]
            for ja, Ja, _ in jac:
                # u-q and q-u: -k dy/dq
                R += [d.ravel(), np.full(3 * n, qdof[ja])]
                C += [np.full(3 * n, qdof[ja]), d.ravel()]
                V += [(-k * Ja).ravel(), (-k * Ja).ravel()]
                Ktq[:, ja] += k * Ja.sum(axis=0)
            for ja, jb, Ja, Jb, H in self.second_derivatives(w, jac):
                Kqq[ja, jb] += k * (np.einsum("ai,ai->", Ja, Jb) - np.einsum("ai,ai->", gap, H))
        R.append(np.repeat(tdof, 3))
        C.append(np.tile(tdof, 3))
        V.append((k * ntot * eye).ravel())
        if nj:
            R += [np.repeat(tdof, nj), np.tile(qdof, 3)]
            C += [np.tile(qdof, 3), np.repeat(tdof, nj)]
            V += [Ktq.ravel(), Ktq.ravel()]
            R.append(np.repeat(qdof, nj))
            C.append(np.tile(qdof, nj))
            V.append(Kqq.ravel())
            for p in self.jointpoints:  # locked unused components
                R.append(dof[p][1:])
                C.append(dof[p][1:])
                V.append(np.full(2, k))
        size = self.mesh.npoints * self.mesh.dim
        R, C, V = np.concatenate(R), np.concatenate(C), np.concatenate(V)
        self.results.stiffness = coo_matrix((V, (R, C)), shape=(size, size)).tocsr()
        return self.results.stiffness

    @staticmethod
    def second_derivatives(w, jac):
        """``(ja, jb, dy/dq_a, dy/dq_b, d2y/dq_a dq_b)`` for every pair of joints of one
        body's chain (``w``, ``jac`` from :meth:`kinematics`): the second derivative of a
        node's exact rigid position is ``w_anc x (w_desc x (y - p_desc))`` (the
        descendant's axis and lever both turn with the ancestor joint)."""
        for a, (ja, Ja, ra) in enumerate(jac):
            for b, (jb, Jb, rb) in enumerate(jac):
                anc, desc, rd = (ja, jb, rb) if a <= b else (jb, ja, ra)
                yield ja, jb, Ja, Jb, np.cross(w[anc], np.cross(w[desc], rd))

    # ------------------------------------------------------------------ helpers
    def checkpoint(self):
        """The item keeps no state between increments; an empty checkpoint."""
        return {}

    def restore(self, checkpoint):
        """Nothing to restore (stateless item)."""
        self.results.force = None
        self.results.stiffness = None

    @staticmethod
    def suggest_multiplier(stiffness, nodes, factor: float = 1e7) -> float:
        """Penalty k = ``factor`` times the mean diagonal stiffness (N/mm) of ``nodes`` in
        the sparse tissue ``stiffness`` (e.g. ``solid.assemble.matrix()``), ignoring
        nodes without stiffness (bone interiors)."""
        d = np.asarray(stiffness.diagonal())
        nodes = np.asarray(nodes, dtype=np.int64)
        vals = d[(3 * nodes[:, None] + np.arange(3)).ravel()]
        vals = vals[vals > 0]
        if vals.size == 0:
            raise ValueError("suggest_multiplier: none of the nodes carries tissue stiffness")
        return float(factor * vals.mean())

    def poses(self):
        """Current rigid displacement (mm) of every body's nodes, ``{name: (n, 3)}``."""
        _, _, _, _, per_body = self.kinematics()
        return {name: y - self.mesh.points[nodes] for name, (nodes, _, y, _) in per_body.items()}
