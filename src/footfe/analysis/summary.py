"""Summary of a converged step: contact outputs, force and moment balance, bones (mm, N).

:func:`step_summary` reads the current state of a :class:`~footfe.analysis.Problem` and
returns a JSON-ready dict: per contact the :meth:`ContactOutput.summary` (force, area,
peak and mean pressure, centre of pressure) and the peak of a 4 sensors/cm^2 grid; the
total contact force; the plate force balance (force control); the ground reaction force
as given (medio-lateral, antero-posterior, vertical) and in the foot frame, with its
balance; the joint angles and moments and the moment balance about the midfoot (joint
chain); the rigidity of every bone (largest change of a distance between its nodes over
the bone's length); given the solver's residual, the reaction of the clamped midfoot.
"""

from __future__ import annotations

import numpy as np

from ..model.spec import lateral_y
from ..solve.items import ContactOutput, RigidDiskContact

__all__ = ["bone_rigidity", "step_summary"]


def bone_rigidity(points, u, nodes, sample: int = 200) -> float:
    """Largest change of distance between the ``nodes`` (a sample of ``sample`` of them)
    relative to their largest distance: 0 for a rigid motion.

    >>> import numpy as np
    >>> X = np.random.default_rng(0).random((20, 3))
    >>> bone_rigidity(X, np.tile([1.0, 2.0, 3.0], (20, 1)), np.arange(20)) < 1e-12
    True
    """
    nodes = np.asarray(nodes)
    if len(nodes) > sample:
        nodes = nodes[np.linspace(0, len(nodes) - 1, sample).astype(int)]
    X = np.asarray(points)[nodes]
    x = X + np.asarray(u)[nodes]
    d0 = np.linalg.norm(X[:, None] - X[None], axis=2)
    d1 = np.linalg.norm(x[:, None] - x[None], axis=2)
    length = max(float(d0.max()), 1e-12)
    return float(np.abs(d1 - d0).max() / length)


def step_summary(problem, spec, residual=None) -> dict:
    """Summary of the current (converged) state of ``problem`` for the load step ``spec``
    (a :class:`~footfe.model.LoadStep`); see the module docstring.

    ``residual``: the solver's residual at convergence (``StepResult.force``, N; with
    eliminated bones the reduced ``T^T r``, whose entry at the clamped reference point
    includes the force the bones carry to it). With it and a clamped midfoot the summary
    has ``midfoot_reaction_N``, the force of the support on the foot."""
    mesh = problem.mesh
    u = problem.field[0].values
    out: dict = {"name": spec.name, "contacts": {}}
    total = np.zeros(3)
    moment = np.zeros(3)
    ref_now = mesh.points[problem.refpoint] + u[problem.refpoint]
    for name, item in problem.contacts.items():
        co = ContactOutput.from_contact(item, facets=problem.facets.get(name))
        summ = co.summary()
        summ["sensor_grid_4_per_cm2_peak_MPa"] = (
            float(co.sensor_grid(sensors_per_cm2=4).pressure.max()) if co.normal_force > 0 else 0.0
        )
        out["contacts"][name] = summ
        total += co.total_force
        moment += np.cross(co.points - ref_now, co.force).sum(axis=0)
    out["contact_force_total_N"] = total.tolist()
    if spec.plate_force is not None:
        applied = float(spec.plate_force)
        for name, item in problem.contacts.items():
            if isinstance(item, RigidDiskContact) and item.force_controlled:
                got = out["contacts"][name]["total_force_N"][2]
                out["plate_force_balance_rel"] = abs(got - applied) / abs(applied)
    side = lateral_y(problem.model.mesh)
    if spec.grf is not None and "midfoot" in problem.loads:
        grf = spec.grf_xyz(side)
        ml, ap, v = (float(c) for c in spec.grf)
        out["grf_input_N"] = {"medio_lateral_positive_lateral": ml, "antero_posterior_positive_anterior": ap,
                              "vertical_positive_up": v}
        # the foot frame's +y is medial for a right foot and lateral for a left one
        out["grf_foot_frame_N"] = {"x_anterior": float(grf[0]), "y_medial" if side < 0 else "y_lateral": float(grf[1]),
                                   "z_up": float(grf[2])}
        out["grf_N"] = grf.tolist()
        out["grf_balance_rel"] = float(np.linalg.norm(total - grf) / np.linalg.norm(grf))
    if problem.chain is not None:
        ch = problem.chain
        ch.assemble.vector()
        out["joint_angle_rad"] = dict(ch.results.joint_angle)
        out["joint_moment_Nmm"] = dict(ch.results.joint_moment)
        out["rigid_violation_mm"] = ch.results.violation
        m_chain = np.sum([m for m in ch.results.body_moment.values()], axis=0)
        length = float(np.ptp(mesh.points[: problem.n_foot_points, 0]))
        out["moment_about_midfoot_contacts_Nmm"] = moment.tolist()
        out["moment_about_midfoot_bones_Nmm"] = m_chain.tolist()
        if spec.grf is not None:
            scale = np.linalg.norm(spec.grf_xyz(side)) * length
            out["moment_balance_rel"] = float(np.linalg.norm(moment + m_chain) / scale)
    if residual is not None and "midfoot" in problem.boundaries:
        r = np.asarray(residual, dtype=float)
        dof = np.asarray(problem.boundaries["midfoot"].dof)
        out["midfoot_reaction_N"] = [float(r[dof[dof % 3 == k]].sum()) for k in range(3)]
    out["bone_rigidity_rel"] = {b: bone_rigidity(mesh.points, u, n) for b, n in problem.bone_nodes.items() if len(n) > 1}
    return out
