"""Static equilibrium of the rigid bones of a solved joint-chain model, from the forces
that everything but the chain exerts on them (mm, N, N mm); shared by the joint tests."""

import numpy as np
from scipy.spatial.transform import Rotation


def nodal_forces_on_bones(problem):
    """Force (N) that everything but the joint chain (tissue bodies, floor contact) exerts
    on each node: minus the sum of their residuals, so the chain's own bookkeeping is not
    used."""
    n = problem.field[0].values.size
    r = np.zeros(n)
    loads = [id(item) for item in problem.loads.values()]
    for item in problem.items:
        if item is problem.chain or id(item) in loads:
            continue
        r += np.asarray(item.assemble.vector().toarray()).ravel()[:n]
    return -r.reshape(-1, 3)


def moment_on_subtree(problem, summary, joint, subtree):
    """Moment (N mm) about the current axis of ``joint`` of the forces on the nodes of the
    bones in ``subtree``; the joint must apply its negative to hold the angle."""
    u = problem.field[0].values
    X = problem.mesh.points
    joints = {j.name: j for j in problem.chain.joints}
    t = u[problem.refpoint]
    j = joints[joint]
    pivot, axis = np.asarray(j.pivot) + t, np.asarray(j.axis)
    if j.parent is not None:  # MTP: pivot and axis are carried by the metatarsal's rotation
        tmt = joints[f"TMT{joint[-1]}"]
        R = Rotation.from_rotvec(np.asarray(tmt.axis) * summary["joint_angle_rad"][tmt.name]).as_matrix()
        pivot = np.asarray(tmt.pivot) + t + R @ (np.asarray(j.pivot) - tmt.pivot)
        axis = R @ axis
    f = nodal_forces_on_bones(problem)
    nodes = np.concatenate([problem.bone_nodes[b] for b in subtree])
    return float(np.cross(X[nodes] + u[nodes] - pivot, f[nodes]).sum(axis=0) @ axis)
