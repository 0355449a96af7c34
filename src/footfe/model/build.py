"""Turn a :class:`footfe.model.spec.Model` into FE items and run it (mm, N, MPa, rad).

:func:`build` appends the extra points the items need (plate / floor / cast centres,
the midfoot reference point, one point per joint) and the foam-mat mesh to the foot
mesh, creates the tissue bodies (:class:`footfe.solve.FEModel`), the contact items
(:mod:`footfe.model.contact`, :mod:`footfe.model.contact_surface`), the rigid bones
(exact Dirichlet poses or a :class:`~footfe.model.rigid.RigidChain`) and one
:class:`footfe.solve.Step` per load step. :func:`run` solves it with
:class:`footfe.solve.Solver` and collects per step: contact outputs, force and moment
balance, bone rigidity, joint moments, Newton iterations; optionally a VTU file per
step and a JSON summary.

Penalties are relative: a contact's penalty factor (default 10) and the bone penalty
(default 1e6) multiply the mean diagonal stiffness (N/mm) of the undeformed tissue at the
nodes concerned.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..mesh.core import FootMesh
from .contact import RigidDiskContact, RigidPlaneContact, RigidSurfaceContact, TriangleSurface
from .contact_output import ContactOutput
from .contact_surface import outward_quads
from .rigid import RevoluteJoint, RigidChain, rigid_displacements
from .spec import Cast, Floor, FoamMat, Model, Plate, lateral_y

__all__ = ["Built", "build", "run", "study_joints", "dorsal_cast_surface", "mat_mesh"]


def _resolve_material(m):
    from ..materials import get
    from ..materials.models import Material

    if isinstance(m, Material):
        return m
    if isinstance(m, str):
        return get(m)
    raise ValueError(f"material must be a footfe Material or a preset name, got {m!r}")


def study_joints(mesh: FootMesh, bones=None) -> list[RevoluteJoint]:
    """The study's joint chain from the mesh landmarks: ``TMTi`` (child ``MTi``, pivot
    ``MTi_base_centre``) and ``MTPi`` (child ``PHi``, parent ``MTi``, pivot
    ``MTHi_centre``); axes medio-lateral, perpendicular to the metatarsal's horizontal
    direction, oriented so that positive angles lift the distal end (dorsiflexion)."""
    present = set(np.unique(mesh.bone)) - {""} if bones is None else set(bones)
    joints = []
    for i in range(1, 6):
        mt, ph = f"MT{i}", f"PH{i}"
        if mt not in present:
            continue
        try:
            base = mesh.landmarks[f"MT{i}_base_centre"]
            head = mesh.landmarks[f"MTH{i}_centre"]
        except KeyError as exc:
            raise ValueError(f"mesh has no landmark {exc.args[0]!r}, needed for the joints of {mt}") from None
        d = np.array([head[0] - base[0], head[1] - base[1], 0.0])
        if not np.linalg.norm(d) > 0:
            raise ValueError(f"landmarks of {mt}: base and head centre coincide in plan view")
        axis = np.cross(d / np.linalg.norm(d), [0.0, 0.0, 1.0])
        joints.append(RevoluteJoint(f"TMT{i}", mt, pivot=tuple(base), axis=tuple(axis)))
        if ph in present:
            joints.append(RevoluteJoint(f"MTP{i}", ph, pivot=tuple(head), axis=tuple(axis), parent=mt))
    return joints


def _vertex_normals(points, quads, n):
    x = points[quads]
    fn = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1])  # area-weighted (x2)
    vn = np.zeros((n, 3))
    np.add.at(vn, quads, np.repeat(fn[:, None], 4, axis=1))
    norm = np.linalg.norm(vn, axis=1)
    used = norm > 0
    vn[used] /= norm[used, None]
    return vn, used


def dorsal_cast_surface(mesh: FootMesh, offset: float = 1.0, smoothing: int = 5, surface: str = "dorsal"):
    """The dorsal cast as a :class:`TriangleSurface`: the outward-oriented quads of
    ``mesh.surface_sets[surface]``, each vertex moved ``offset`` mm along its
    (area-weighted) outward normal after ``smoothing`` Taubin (non-shrinking) smoothing
    passes of the surface; vertices that smoothing moved inwards are pushed back out first,
    so the cast never dips into the skin (it bridges the clefts between toes).
    Triangles face the foot."""
    if surface not in mesh.surface_sets or len(mesh.surface_sets[surface]) == 0:
        raise ValueError(f"mesh has no surface set {surface!r} for the cast")
    quads = np.asarray(mesh.surface_sets[surface])
    if quads.shape[1] != 4:
        raise ValueError("the dorsal cast needs a quad surface (3-D hexahedral mesh)")
    quads = outward_quads(mesh, quads)
    n = mesh.n_points
    vn, used = _vertex_normals(mesh.points, quads, n)
    idx = np.flatnonzero(used)
    # neighbours along quad edges
    edges = np.concatenate([quads[:, [0, 1]], quads[:, [1, 2]], quads[:, [2, 3]], quads[:, [3, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    base = mesh.points.copy()
    cnt = np.zeros(n)
    for a in (0, 1):
        np.add.at(cnt, edges[:, a], 1.0)

    def laplace(x, w):
        acc = np.zeros((n, 3))
        for a, b in ((0, 1), (1, 0)):
            np.add.at(acc, edges[:, a], x[edges[:, b]])
        y = x.copy()
        y[idx] = x[idx] + w * (acc[idx] / cnt[idx, None] - x[idx])
        return y

    # Taubin lambda|mu smoothing: removes the staircase of the voxel-based skin without
    # the shrinkage of plain Laplacian smoothing (which would push the cast into the toes)
    for _ in range(int(smoothing)):
        base = laplace(laplace(base, 0.5), -0.53)
    vn, _ = _vertex_normals(base, quads, n)
    # a cast does not dip into the skin: where smoothing moved a vertex inwards (peaks of
    # the toes), push it back out to its original height along the normal
    inward = np.maximum(0.0, np.einsum("ij,ij->i", mesh.points - base, vn))
    verts = base + (offset + inward)[:, None] * vn
    remap = -np.ones(n, dtype=np.int64)
    remap[idx] = np.arange(len(idx))
    q = remap[quads]
    tris = np.concatenate([q[:, [0, 2, 1]], q[:, [0, 3, 2]]])  # reversed: normals face the foot
    return TriangleSurface(verts[idx], tris)


def mat_mesh(mesh: FootMesh, spec: FoamMat, top_z: float, nodes: np.ndarray):
    """Hexahedral mat (points, cells, top quads, bottom node ids local) under the
    footprint of ``nodes`` (mm), top at ``top_z``."""
    import felupe as fem

    xy = mesh.points[nodes, :2]
    lo = xy.min(axis=0) - spec.margin
    hi = xy.max(axis=0) + spec.margin
    if spec.element_size is None:
        q = mesh.points[mesh.surface_sets["plantar"]]
        h = float(np.linalg.norm(q[:, 1] - q[:, 0], axis=1).mean())
    else:
        h = float(spec.element_size)
    nx, ny = (np.maximum(2, np.ceil((hi - lo) / h).astype(int)) + 1).tolist()
    box = fem.Cube(a=(lo[0], lo[1], top_z - spec.thickness), b=(hi[0], hi[1], top_z), n=(nx, ny, int(spec.layers) + 1))
    pts, cells = box.points, box.cells
    top = cells[:, 4:8]
    top = top[np.all(np.isclose(pts[top, 2], top_z), axis=1)]
    bottom = np.flatnonzero(np.isclose(pts[:, 2], top_z - spec.thickness))
    return pts, cells, top, bottom


@dataclass
class Built:
    """The FE problem of a Model (see :func:`build`)."""

    model: Model
    mesh: FootMesh
    fe: object
    items: list
    boundaries: dict
    steps: list
    contacts: dict = field(default_factory=dict)
    facets: dict = field(default_factory=dict)
    chain: RigidChain | None = None
    refpoint: int | None = None
    loads: dict = field(default_factory=dict)
    bone_nodes: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    symmetric: bool = True
    notes: list = field(default_factory=list)


def _stiffness_diag(fe):
    d = np.zeros(fe.ndof)
    for body in fe.items:
        body.field.link(fe.field)
        K = body.assemble.matrix()
        dd = np.asarray(K.diagonal()).ravel()
        d[: len(dd)] += dd
    return d.reshape(-1, 3)


def _mean_stiffness(diag, nodes, what):
    vals = diag[np.asarray(nodes, dtype=np.int64)]
    vals = vals[vals > 0]
    if vals.size == 0:
        raise ValueError(f"{what}: none of its nodes carries tissue stiffness")
    return float(vals.mean())


def build(model: Model) -> Built:
    """Build the FE problem of ``model``; see the module docstring."""
    import felupe as fem

    from ..solve import FEModel, Step

    mesh0 = model.mesh
    if not isinstance(mesh0, FootMesh) or mesh0.dim != 3:
        raise ValueError("Model.mesh must be a 3-D FootMesh")
    for name in ("plantar", "proximal"):
        if name not in mesh0.node_sets:
            raise ValueError(f"Model.mesh has no node set {name!r} (run footfe.mesh standard sets)")
    if not model.steps:
        raise ValueError("Model.steps is empty")
    materials = {t: _resolve_material(m) for t, m in model.materials.items()}
    if "bone" in materials and not materials["bone"].is_rigid:
        raise ValueError("the bone material must be Rigid")
    materials.setdefault("bone", _resolve_material("bone"))
    bones = [b for b in np.unique(mesh0.bone) if b]
    bone_nodes = {b: mesh0.node_sets.get(f"bone:{b}", mesh0.nodes_of_cells(np.flatnonzero(mesh0.bone == b))) for b in bones}
    is_bone = np.zeros(mesh0.n_points, dtype=bool)
    for nodes in bone_nodes.values():
        is_bone[nodes] = True
    # contact candidates: plantar skin nodes, not on a bone and not on the proximal cut
    # (those are clamped or carried by the rigid midfoot: a plate pressing on them
    # measured a spurious 2.5 MPa peak at the cut edge of the 4 mm phantom)
    plantar = np.setdiff1d(mesh0.node_sets["plantar"], np.union1d(np.flatnonzero(is_bone), mesh0.node_sets["proximal"]))
    zmin = float(mesh0.points[plantar, 2].min())
    # ---- geometry additions: mat mesh, then extra points
    points = [mesh0.points]
    cells = [mesh0.cells]
    tissue = [mesh0.tissue]
    bone = [mesh0.bone]
    n0 = mesh0.n_points
    mats = [c for c in model.contacts if isinstance(c, FoamMat)]
    if len(mats) > 1:
        raise ValueError("at most one FoamMat")
    extra: dict[str, int] = {}
    mat_info = None
    if mats:
        spec = mats[0]
        mp, mc, mtop, mbottom = mat_mesh(mesh0, spec, zmin + 0.0, plantar)
        mat_info = (spec, n0 + mtop, n0 + mbottom)
        points.append(mp)
        cells.append(mc + n0)
        tissue.append(np.full(len(mc), "mat"))
        bone.append(np.full(len(mc), ""))
        materials.setdefault("mat", _resolve_material(spec.material))
    npts = sum(len(p) for p in points)
    centre_xy = mesh0.points[plantar, :2].mean(axis=0)
    new_pts = []

    def add_point(name, xyz):
        extra[name] = npts + len(new_pts)
        new_pts.append(np.asarray(xyz, dtype=float))

    for c in model.contacts:
        if isinstance(c, Plate):
            cxy = centre_xy if c.centre_xy is None else np.asarray(c.centre_xy, float)
            inside = np.linalg.norm(mesh0.points[plantar, :2] - cxy, axis=1) <= c.diameter / 2
            z = (mesh0.points[plantar[inside], 2].min() if np.any(inside) else zmin) + c.overlap
            add_point(c.name, [cxy[0], cxy[1], z])
        elif isinstance(c, Floor):
            add_point(c.name, [centre_xy[0], centre_xy[1], zmin + c.overlap])
        elif isinstance(c, Cast):
            add_point(c.name, mesh0.points.mean(axis=0))
    proximal = mesh0.node_sets["proximal"]
    add_point("midfoot", mesh0.points[proximal].mean(axis=0))
    joints = study_joints(mesh0) if model.bones == "joints" else []
    for j in joints:
        add_point(f"joint:{j.name}", j.pivot)
    points.append(np.array(new_pts).reshape(-1, 3))
    mesh = FootMesh(
        np.vstack(points), np.vstack(cells), np.concatenate(tissue), np.concatenate(bone),
        node_sets=dict(mesh0.node_sets), surface_sets=dict(mesh0.surface_sets), landmarks=dict(mesh0.landmarks),
    )
    fe = FEModel(mesh, materials)
    field_ = fe.field
    u0 = field_[0]
    diag = _stiffness_diag(fe)
    idx = np.arange(mesh.n_points)
    items = list(fe.items)
    boundaries: dict = {}
    contacts: dict = {}
    facets: dict = {}
    loads: dict = {}
    symmetric = True
    notes: list = []
    q = mesh0.points[mesh0.surface_sets["plantar"]]
    smooth = 0.01 * float(np.linalg.norm(q[:, 1] - q[:, 0], axis=1).mean())  # 1 % of the skin element

    def point_boundary(p, skip=(0, 0, 0), value=0.0):
        return fem.Boundary(u0, mask=idx == p, skip=skip, value=value)

    for c in model.contacts:
        if isinstance(c, (Plate, Floor)):
            k = c.penalty * _mean_stiffness(diag, plantar, c.name)
            kw = dict(friction=c.friction, multiplier=k, multiplier_tangential=k, augmented=c.augmented, name=c.name,
                      symmetric=c.symmetric_tangent,
                      smoothing=smooth, elastic_slip=5 * smooth if c.elastic_slip == "auto" else c.elastic_slip)
            p = extra[c.name]
            if isinstance(c, Plate):
                force = c.control == "force"
                item = RigidDiskContact(field_, plantar, p, c.diameter, force_controlled=force, **kw)
                if force:
                    boundaries[f"{c.name}:xy"] = point_boundary(p, skip=(0, 0, 1))
                    loads[c.name] = fem.PointLoad(field_, [p])
                    items.append(loads[c.name])
                else:
                    boundaries[f"{c.name}:xy"] = point_boundary(p, skip=(0, 0, 1))
                    boundaries[f"{c.name}:z"] = point_boundary(p, skip=(1, 1, 0))
            else:
                item = RigidPlaneContact(field_, plantar, p, **kw)
                boundaries[c.name] = point_boundary(p)
            symmetric = symmetric and (c.friction == 0 or c.symmetric_tangent)
            contacts[c.name] = item
            facets[c.name] = mesh0.surface_sets["plantar"]
            items.append(item)
        elif isinstance(c, Cast):
            if "dorsal" not in mesh0.node_sets:
                raise ValueError("Model.mesh has no node set 'dorsal' for the cast")
            quads = outward_quads(mesh0, mesh0.surface_sets["dorsal"])
            xq = mesh0.points[quads]
            nq = np.cross(xq[:, 2] - xq[:, 0], xq[:, 3] - xq[:, 1])
            up = quads[nq[:, 2] / np.linalg.norm(nq, axis=1) > c.min_normal_z]
            cast_mesh = FootMesh(mesh0.points, mesh0.cells, mesh0.tissue, surface_sets={"cast": up})
            surf = dorsal_cast_surface(cast_mesh, c.offset, c.smoothing, surface="cast")
            dorsal = np.setdiff1d(np.unique(up), np.union1d(proximal, np.flatnonzero(is_bone)))
            g0 = surf.evaluate(mesh0.points[dorsal])[0]
            if np.any(g0 < 0):
                # nodes in clefts / under overhangs that the offset surface passes over
                notes.append(f"cast: {int(np.sum(g0 < 0))} of {len(dorsal)} dorsal nodes start behind the "
                             f"offset surface (min gap {g0.min():.2f} mm) and are left out of the cast contact")
                dorsal = dorsal[g0 >= 0]
            k = c.penalty * _mean_stiffness(diag, dorsal, c.name)
            item = RigidSurfaceContact(field_, dorsal, extra[c.name], surf, friction=c.friction, multiplier=k,
                                       multiplier_tangential=k, name=c.name, smoothing=smooth,
                                       small_sliding=c.small_sliding and c.friction == 0)
            boundaries[c.name] = point_boundary(extra[c.name])
            symmetric = symmetric and c.friction == 0
            contacts[c.name] = item
            facets[c.name] = up
            items.append(item)
        elif isinstance(c, FoamMat):
            from .contact_surface import NodeToSurfaceContact

            spec, top, bottom = mat_info
            k = c.penalty * _mean_stiffness(diag, plantar, c.name)
            item = NodeToSurfaceContact(field_, plantar, top, friction=c.friction, multiplier=k, name=c.name)
            boundaries[f"{c.name}:bottom"] = fem.Boundary(u0, mask=np.isin(idx, bottom))
            symmetric = symmetric and c.friction == 0
            contacts[c.name] = item
            facets[c.name] = mesh0.surface_sets["plantar"]
            items.append(item)
    # ---- midfoot and bones
    ref = extra["midfoot"]
    prox_soft = np.setdiff1d(proximal, np.flatnonzero(is_bone))
    chain = None
    bone_bcs = {}
    if model.midfoot == "fixed":
        # the proximal cut face is clamped, except bone nodes on it (they follow their bone)
        boundaries["midfoot"] = fem.Boundary(u0, mask=np.isin(idx, np.union1d(prox_soft, [ref])))
    if model.bones == "poses":
        for b, nodes in bone_nodes.items():
            bone_bcs[b] = fem.Boundary(u0, mask=np.isin(idx, nodes), value=np.zeros(3 * len(nodes)))
        boundaries.update({f"bone:{b}": bc for b, bc in bone_bcs.items()})
        if model.midfoot == "free":
            raise ValueError("bones='poses' needs midfoot='fixed' (poses are absolute)")
    else:
        bodies = {}
        if model.midfoot == "free":
            bodies["midfoot"] = prox_soft
            loads["midfoot"] = fem.PointLoad(field_, [ref])
            items.append(loads["midfoot"])
        taken = np.zeros(mesh.n_points, dtype=bool)
        taken[bodies.get("midfoot", np.zeros(0, np.int64))] = True
        for b in sorted(bone_nodes, key=lambda name: (not name.startswith("MT"), name)):
            nodes = bone_nodes[b]
            shared = taken[nodes]
            if np.any(shared):
                # bones that touch (e.g. a coarse mesh closing the MTP joint gap): the
                # shared nodes go with the parent metatarsal
                notes.append(f"{b}: {int(shared.sum())} nodes shared with another bone are carried by that bone")
                nodes = nodes[~shared]
            taken[nodes] = True
            bodies[b] = nodes
            bone_nodes[b] = nodes
        allnodes = np.concatenate(list(bodies.values()))
        k = model.bone_penalty * _mean_stiffness(diag, allnodes, "bones")
        jp = [extra[f"joint:{j.name}"] for j in joints]
        chain = RigidChain(field_, bodies, joints, ref, jp, multiplier=k)
        items.append(chain)
        for j in joints:
            p = extra[f"joint:{j.name}"]
            if j.name in model.moment_controlled:
                loads[f"joint:{j.name}"] = fem.PointLoad(field_, [p])
                items.append(loads[f"joint:{j.name}"])
            else:
                boundaries[f"joint:{j.name}"] = point_boundary(p, skip=(0, 1, 1))
    # ---- steps
    steps = []
    for s in model.steps:
        ramp = {}
        for c in model.contacts:
            if isinstance(c, Plate):
                if c.control == "force":
                    if s.plate_force is None:
                        raise ValueError(f"step {s.name!r}: force-controlled plate needs plate_force (N)")
                    ramp[loads[c.name]] = [0.0, 0.0, float(s.plate_force)]
                else:
                    if s.plate_travel is None:
                        raise ValueError(f"step {s.name!r}: displacement-controlled plate needs plate_travel (mm)")
                    ramp[boundaries[f"{c.name}:z"]] = float(s.plate_travel)
        if "midfoot" in loads:
            if s.grf is None:
                raise ValueError(f"step {s.name!r}: a free midfoot needs the GRF (N)")
            ramp[loads["midfoot"]] = (-s.grf_xyz(lateral_y(model.mesh))).tolist()
        for name in list(s.joint_angles) + list(s.joint_moments):
            if name not in {j.name for j in joints}:
                raise ValueError(f"step {s.name!r}: unknown joint {name!r}; the model has {[j.name for j in joints]}")
        for j in joints:
            if j.name in model.moment_controlled:
                ramp[loads[f"joint:{j.name}"]] = [float(s.joint_moments.get(j.name, 0.0)), 0.0, 0.0]
            elif j.name in s.joint_moments:
                raise ValueError(f"step {s.name!r}: joint {j.name!r} is angle-controlled; list it in moment_controlled")
            else:
                ramp[boundaries[f"joint:{j.name}"]] = float(s.joint_angles.get(j.name, 0.0))
        for b, pose in s.bone_poses.items():
            if b not in bone_bcs:
                raise ValueError(f"step {s.name!r}: no posed bone {b!r}; posed bones are {sorted(bone_bcs)}")
            centre = pose.centre
            if centre is None:
                key = f"{b}_base_centre" if b.startswith("MT") else f"MTH{b[2:]}_centre"
                centre = mesh.landmarks.get(key, mesh.points[bone_nodes[b]].mean(axis=0))
            u = rigid_displacements(mesh.points[bone_nodes[b]], pose.rotation, centre, pose.translation)
            ramp[bone_bcs[b]] = u.ravel()
        steps.append(Step(s.name, ramp, increments=s.increments, grow=s.grow))
    return Built(model, mesh, fe, items, boundaries, steps, contacts, facets, chain, ref, loads, bone_nodes, extra,
                 symmetric, notes + list(fe.notes))


def _rigidity(mesh, u, nodes, sample=200):
    """Largest change of distance between bone nodes relative to the bone length."""
    nodes = np.asarray(nodes)
    if len(nodes) > sample:
        nodes = nodes[np.linspace(0, len(nodes) - 1, sample).astype(int)]
    X = mesh.points[nodes]
    x = X + u[nodes]
    d0 = np.linalg.norm(X[:, None] - X[None], axis=2)
    d1 = np.linalg.norm(x[:, None] - x[None], axis=2)
    length = max(float(d0.max()), 1e-12)
    return float(np.abs(d1 - d0).max() / length)


def step_summary(built: Built, step_spec, solver=None) -> dict:
    """Summary of the current (converged) state: contact outputs, balances, bones."""
    mesh = built.mesh
    u = built.fe.field[0].values
    out: dict = {"name": step_spec.name, "contacts": {}}
    total = np.zeros(3)
    moment = np.zeros(3)
    ref_now = mesh.points[built.refpoint] + u[built.refpoint]
    for name, item in built.contacts.items():
        co = ContactOutput.from_contact(item, facets=built.facets.get(name))
        summ = co.summary()
        summ["sensor_grid_4_per_cm2_peak_MPa"] = (
            float(co.sensor_grid(sensors_per_cm2=4).pressure.max()) if co.normal_force > 0 else 0.0
        )
        out["contacts"][name] = summ
        total += co.total_force
        moment += np.cross(co.points - ref_now, co.force).sum(axis=0)
    out["contact_force_total_N"] = total.tolist()
    if step_spec.plate_force is not None:
        applied = float(step_spec.plate_force)
        for name, item in built.contacts.items():
            if isinstance(item, RigidDiskContact) and item.force_controlled:
                got = out["contacts"][name]["total_force_N"][2]
                out["plate_force_balance_rel"] = abs(got - applied) / abs(applied)
    if step_spec.grf is not None and "midfoot" in built.loads:
        grf = step_spec.grf_xyz(lateral_y(built.model.mesh))
        out["grf_N"] = grf.tolist()
        out["grf_balance_rel"] = float(np.linalg.norm(total - grf) / np.linalg.norm(grf))
    if built.chain is not None:
        ch = built.chain
        ch.assemble.vector()
        out["joint_angle_rad"] = dict(ch.results.joint_angle)
        out["joint_moment_Nmm"] = dict(ch.results.joint_moment)
        out["rigid_violation_mm"] = ch.results.violation
        m_chain = np.sum([m for m in ch.results.body_moment.values()], axis=0)
        length = float(np.ptp(mesh.points[: built.model.mesh.n_points, 0]))
        out["moment_about_midfoot_contacts_Nmm"] = moment.tolist()
        out["moment_about_midfoot_bones_Nmm"] = m_chain.tolist()
        if step_spec.grf is not None:
            scale = np.linalg.norm(step_spec.grf_xyz(lateral_y(built.model.mesh))) * length
            out["moment_balance_rel"] = float(np.linalg.norm(moment + m_chain) / scale)
    out["bone_rigidity_rel"] = {b: _rigidity(mesh, u, n) for b, n in built.bone_nodes.items() if len(n) > 1}
    return out


@dataclass
class RunResult:
    """Results of :func:`run`: per-step summaries, solver statistics, files written."""

    steps: list
    solver: dict
    files: list
    wall_s: float

    def to_dict(self) -> dict:
        return {"steps": self.steps, "solver": self.solver, "files": self.files, "wall_s": self.wall_s}

    def write_json(self, path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2, default=float))
        return path


def run(model_or_built, out_dir=None, prefix: str = "step", verbose: bool = False, **solver_kwargs) -> RunResult:
    """Solve a :class:`Model` (or a :class:`Built`); write ``<prefix>_<i>_<name>.vtu`` per
    step and ``summary.json`` into ``out_dir`` if given."""
    from ..solve import Solver
    from ..solve.results import write_vtu

    built = model_or_built if isinstance(model_or_built, Built) else build(model_or_built)
    t0 = time.perf_counter()
    files: list = []
    summaries: list = []
    specs = iter(built.model.steps)
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)

    def post(solver):
        spec = next(specs)
        s = step_summary(built, spec, solver)
        summaries.append(s)
        if out_dir is not None:
            f = out_dir / f"{prefix}_{len(summaries)}_{spec.name}.vtu"
            write_vtu(f, built.fe)
            files.append(str(f))
        return s

    # rtol_force 1e-6 of the reaction norm: force balances to ~1e-6 (the scenarios
    # need 1e-3); 1e-8 costs one more Newton iteration per increment
    kwargs = dict(symmetric=built.symmetric, verbose=verbose, rtol_force=1e-6)
    kwargs.update(built.model.solver)
    kwargs.update(solver_kwargs)
    solver = Solver(built.fe.field, built.items, built.boundaries, post=post, **kwargs)
    res = solver.solve(built.steps)
    for s, sr in zip(summaries, res.steps):
        s["newton_iterations"] = sr.iterations
        s["increments"] = len(sr.increments)
    wall = time.perf_counter() - t0
    stats = {"linear_solver": res.linear_solver if hasattr(res, "linear_solver") else None,
             "timings": {k: float(v) for k, v in res.timings.items()} if hasattr(res, "timings") else {}}
    result = RunResult(summaries, stats, files, wall)
    if out_dir is not None:
        files.append(str(result.write_json(out_dir / "summary.json")))
    return result
