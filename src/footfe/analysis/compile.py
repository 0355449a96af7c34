"""Compile a :class:`footfe.model.Model` into a solvable :class:`Problem` (mm, N, MPa, rad).

The stages, in order, each a short function:

1. :func:`check` -- the spec against its mesh (sets, landmarks, joints, step loads), in
   milliseconds, before anything heavy.
2. geometry -- the foam mat's cells (with its pad, soft plug or total-contact top:
   :mod:`.mat_shapes`, quality checked) and the extra points (plate / floor / cast centres,
   midfoot reference point, one point per joint) appended to the foot mesh.
3. tissue bodies -- :class:`footfe.solve.TissueBodies` with the resolved materials.
4. penalties -- absolute stiffnesses (N/mm per node) from the reference materials: a
   contact's factor times the mean diagonal tissue stiffness at its nodes, the bone
   factor times that of the bone nodes (penalty bones only). Decided once;
   :meth:`Problem.with_materials`
   keeps them.
5. contacts -- plate, floor, dorsal cast, foam mat, with their boundaries and loads.
6. bones and joints -- exact Dirichlet poses, or the :class:`~footfe.solve.items.RigidChain`
   with angle- or moment-controlled joints, its bones eliminated
   (:class:`~footfe.solve.reduction.RigidElimination`, ``Model.rigid_bones="eliminate"``,
   the default) or held by a penalty (``"penalty"``; docs/model.md compares them).
7. steps -- one :class:`~footfe.solve.RampStep` per :class:`~footfe.model.LoadStep`.

Example
-------
>>> from footfe.model.examples import plate_block_model
>>> problem = compile(plate_block_model())
>>> sorted(problem.points), [s.name for s in problem.steps], problem.penalties.bones is None
(['midfoot', 'plate'], ['1N'], True)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..mesh.core import FootMesh
from ..model.joints import study_joints
from ..model.kinematics import rigid_displacements
from ..model.spec import Cast, Floor, FoamMat, Model, Plate, lateral_y
from ..solve.bodies import TissueBodies
from ..solve.items import NodeToSurfaceContact, RigidChain, RigidDiskContact, RigidPlaneContact, RigidSurfaceContact
from ..solve.approach import TravelApproach
from ..solve.reduction import RigidElimination
from ..solve.steps import RampStep
from .geometry import cast_contact_geometry, chain_bones, foot_nodes
from .mat_shapes import mat_mesh_with, plug_material
from .problem import Penalties, Problem, resolve_material

__all__ = ["check", "compile"]


@dataclass
class _Geometry:
    """What stage 2 adds: the full mesh and the node sets the items are made of."""

    mesh: FootMesh
    n_foot: int
    plantar: np.ndarray  # contact candidates under the foot
    proximal: np.ndarray
    is_bone: np.ndarray
    bone_nodes: dict
    points: dict
    joints: list
    mat: tuple | None = None  # (spec, top quads, bottom nodes, skin nodes in contact), global indices


@dataclass
class _Parts:
    """The items, boundaries and loads of stages 5-6, in assembly order."""

    items: list
    boundaries: dict = field(default_factory=dict)
    contacts: dict = field(default_factory=dict)
    facets: dict = field(default_factory=dict)
    loads: dict = field(default_factory=dict)
    bone_bcs: dict = field(default_factory=dict)
    chain: RigidChain | None = None
    reduction: RigidElimination | None = None
    approaches: dict = field(default_factory=dict)  # contact name -> TravelApproach of its first step
    symmetric: bool = True
    notes: list = field(default_factory=list)


def check(model: Model) -> None:
    """Stage 1: every check that needs no FE work (raises ValueError with the reason)."""
    mesh = model.mesh
    if not isinstance(mesh, FootMesh) or mesh.dim != 3:
        raise ValueError("Model.mesh must be a 3-D FootMesh")
    for name in ("plantar", "proximal"):
        if name not in mesh.node_sets:
            raise ValueError(f"Model.mesh has no node set {name!r} (run footfe.mesh standard sets)")
    if any(isinstance(c, Cast) for c in model.contacts) and "dorsal" not in mesh.node_sets:
        raise ValueError("Model.mesh has no node set 'dorsal' for the cast")
    if not model.steps:
        raise ValueError("Model.steps is empty")
    if sum(isinstance(c, FoamMat) for c in model.contacts) > 1:
        raise ValueError("at most one FoamMat")
    if model.bones == "poses" and model.midfoot == "free":
        raise ValueError("bones='poses' needs midfoot='fixed' (poses are absolute)")
    tissues = set(np.unique(mesh.tissue).tolist())
    missing = sorted(tissues - set(model.materials) - {"bone"})
    if missing:
        raise ValueError(f"no material given for tissue(s) {missing}; materials has {sorted(model.materials)}")
    bones = sorted(set(np.unique(mesh.bone).tolist()) - {""})
    joints = [j.name for j in _chain_joints(mesh, foot_nodes(mesh))] if model.bones == "joints" else []
    for j in () if model.moment_controlled == "all" else model.moment_controlled:
        if j not in joints:
            raise ValueError(f"moment-controlled joint {j!r} is not in the model; it has {joints}")
    plates = [c for c in model.contacts if isinstance(c, Plate)]
    for s in model.steps:
        for p in plates:
            if p.control == "force" and s.plate_force is None:
                raise ValueError(f"step {s.name!r}: force-controlled plate needs plate_force (N)")
            if p.control == "displacement" and s.plate_travel is None:
                raise ValueError(f"step {s.name!r}: displacement-controlled plate needs plate_travel (mm)")
        if model.midfoot == "free" and model.bones == "joints" and s.grf is None:
            raise ValueError(f"step {s.name!r}: a free midfoot needs the GRF (N)")
        for name in list(s.joint_angles) + list(s.joint_moments):
            if name not in joints:
                merged = [j for j in study_joints(mesh) if j.name == name] if model.bones == "joints" else []
                if merged:
                    raise ValueError(f"step {s.name!r}: joint {name!r}: its bone {merged[0].child} has no node of its "
                                     f"own at this mesh size (all shared with its neighbour); refine the mesh or "
                                     f"leave {name} out")
                raise ValueError(f"step {s.name!r}: unknown joint {name!r}; the model has {joints}")
        for name in s.joint_moments:
            if not model.moment_controls(name):
                raise ValueError(f"step {s.name!r}: joint {name!r} is angle-controlled; list it in moment_controlled")
        for b in s.bone_poses:
            if model.bones != "poses" or b not in bones:
                posed = bones if model.bones == "poses" else []
                raise ValueError(f"step {s.name!r}: no posed bone {b!r}; posed bones are {posed}")


def _geometry(model: Model, materials: dict, notes: list) -> _Geometry:
    """Stage 2: mat cells and extra points appended to the foot mesh (a line about a
    shaped mat's mesh quality goes to ``notes``)."""
    mesh0 = model.mesh
    fn = foot_nodes(mesh0)
    bone_nodes, is_bone, proximal, plantar = fn.bone_nodes, fn.is_bone, fn.proximal, fn.plantar
    zmin = float(mesh0.points[plantar, 2].min())
    points, cells, tissue, bone = [mesh0.points], [mesh0.cells], [mesh0.tissue], [mesh0.bone]
    n0 = mesh0.n_points
    mat = None
    for c in model.contacts:
        if isinstance(c, FoamMat):
            m = mat_mesh_with(mesh0, c, zmin, fn.mat_contact)  # shaped to the nodes its contact holds
            mat = (c, n0 + m.top, n0 + m.bottom, fn.mat_contact)
            points.append(m.points)
            cells.append(m.cells + n0)
            tissue.append(m.tissue)
            bone.append(np.full(len(m.cells), ""))
            materials.setdefault("mat", resolve_material(c.material))
            if c.plug is not None:
                materials.setdefault("mat_plug", plug_material(materials["mat"], c.plug))
            if not c.is_flat:
                notes.append(f"{c.name}: {len(m.cells)} cells ({int(np.sum(m.tissue == 'mat_plug'))} in the plug), "
                             f"min scaled Jacobian {m.min_scaled_jacobian:.3f}, top moved down {m.top_shift:.3f} mm "
                             f"so the foot starts on it, top nodes {m.poke:.3f} mm into the skin between its nodes")
    npts = sum(len(p) for p in points)
    centre_xy = mesh0.points[plantar, :2].mean(axis=0)
    extra: dict[str, int] = {}
    new_pts: list = []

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
    add_point("midfoot", mesh0.points[proximal].mean(axis=0))
    joints = _chain_joints(mesh0, fn) if model.bones == "joints" else []
    for j in joints:
        add_point(f"joint:{j.name}", j.pivot)
    points.append(np.array(new_pts).reshape(-1, 3))
    mesh = FootMesh(
        np.vstack(points), np.vstack(cells), np.concatenate(tissue), np.concatenate(bone),
        node_sets=dict(mesh0.node_sets), surface_sets=dict(mesh0.surface_sets), landmarks=dict(mesh0.landmarks),
    )
    return _Geometry(mesh, n0, plantar, proximal, is_bone, bone_nodes, extra, joints, mat)


def _stiffness_diag(bodies: TissueBodies) -> np.ndarray:
    """Diagonal of the undeformed tissue stiffness, (npoints, 3) N/mm."""
    d = np.zeros(bodies.ndof)
    for body in bodies.items:
        body.field.link(bodies.field)
        dd = np.asarray(body.assemble.matrix().diagonal()).ravel()
        d[: len(dd)] += dd
    return d.reshape(-1, 3)


def _mean_stiffness(diag, nodes, what) -> float:
    vals = diag[np.asarray(nodes, dtype=np.int64)]
    vals = vals[vals > 0]
    if vals.size == 0:
        raise ValueError(f"{what}: none of its nodes carries tissue stiffness")
    return float(vals.mean())


def _chain_joints(mesh: FootMesh, fn) -> list:
    """The study's joints of the bones that are bodies of the chain (:func:`chain_bones`)."""
    return study_joints(mesh, bones=list(chain_bones(fn.bone_nodes, mesh.n_points)))


def _rigid_bodies(model: Model, geo: _Geometry, notes: list) -> dict:
    """Node sets of the chain's rigid bodies (:func:`~footfe.analysis.geometry.chain_bones`),
    with a note for every bone that shares nodes or has none of its own."""
    prox_soft = np.setdiff1d(geo.proximal, np.flatnonzero(geo.is_bone))
    bodies = {"midfoot": prox_soft} if model.midfoot == "free" else {}
    own = chain_bones(geo.bone_nodes, geo.mesh.n_points)
    for b, nodes in list(geo.bone_nodes.items()):
        kept = own.get(b, np.zeros(0, np.int64))
        if len(kept) == 0:
            notes.append(f"{b}: every node is shared with another bone at this mesh size; it moves with that "
                         f"bone and has no joint of its own (a finer mesh separates them)")
        elif len(kept) < len(nodes):
            notes.append(f"{b}: {len(nodes) - len(kept)} nodes shared with another bone are carried by that bone")
        geo.bone_nodes[b] = kept
        if len(kept):
            bodies[b] = kept
    return bodies


def _penalties(model: Model, geo: _Geometry, bodies: TissueBodies, cast_nodes: dict, rigid: dict) -> Penalties:
    """Stage 4: absolute penalties from the reference (compile-time) materials."""
    diag = _stiffness_diag(bodies)
    contacts = {}
    for c in model.contacts:
        nodes = cast_nodes[c.name] if isinstance(c, Cast) else geo.plantar
        contacts[c.name] = c.penalty * _mean_stiffness(diag, nodes, c.name)
    bones = None
    if model.bones == "joints" and model.rigid_method() == "penalty":
        bones = model.bone_penalty * _mean_stiffness(diag, np.concatenate(list(rigid.values())), "bones")
    return Penalties(contacts, bones)


#: Probe settings of the travel start on a rigid floor (:class:`TravelApproach`), measured
#: on the barefoot gait instant (docs/solve.md "The first load level on the floor").
FLOOR_APPROACH = {"probes": 8, "reach": 0.5, "grow": 2.0, "share": 0.7, "follow": 0.05}

#: Probe settings of the loading plate's travel start: probing stops at a quarter of the
#: first level, so where one probe already carries that (~4k cells) the path is the single
#: probe's; at ~26k, where the first probe (capped at a quarter element edge) carries 15 of
#: 75 N, the probes follow the stiffening sole (docs/solve.md "Several plate probes").
#: A probe's inadmissible first step is searched (``search_first``): at ~40k the loose
#: probe before it leaves an out-of-balance on the soft fat whose full correction inverts
#: a cell at any travel (docs/solve.md, session 9). The floor's probes keep the cutback.
PLATE_APPROACH = {"probes": 8, "reach": 0.25, "grow": 2.0, "follow": 0.05, "search_first": True}


def _plantar_edge(mesh) -> float:
    """Mean edge (mm) of the plantar skin facets of ``mesh``."""
    q = mesh.points[mesh.surface_sets["plantar"]]
    return float(np.linalg.norm(q[:, 1] - q[:, 0], axis=1).mean())


def _contacts(model: Model, geo: _Geometry, bodies: TissueBodies, penalties: Penalties, casts: dict, parts: _Parts):
    """Stage 5: contact items with their boundaries and loads."""
    import felupe as fem

    field_ = bodies.field
    u0 = field_[0]
    idx = np.arange(geo.mesh.n_points)
    mesh0 = model.mesh
    smooth = 0.01 * _plantar_edge(mesh0)  # 1 % of the skin element

    def point_boundary(p, skip=(0, 0, 0)):
        return fem.Boundary(u0, mask=idx == p, skip=skip)

    for c in model.contacts:
        k = penalties.contacts[c.name]
        if isinstance(c, (Plate, Floor)):
            kw = dict(friction=c.friction, multiplier=k, multiplier_tangential=k, augmented=c.augmented, name=c.name,
                      symmetric=c.symmetric_tangent, smoothing=smooth,
                      elastic_slip=5 * smooth if c.elastic_slip == "auto" else c.elastic_slip)
            p = geo.points[c.name]
            if isinstance(c, Plate):
                force = c.control == "force"
                item = RigidDiskContact(field_, geo.plantar, p, c.diameter, force_controlled=force,
                                        edge_radius=c.edge_radius, **kw)
                parts.boundaries[f"{c.name}:xy"] = point_boundary(p, skip=(0, 0, 1))
                if force:
                    parts.loads[c.name] = fem.PointLoad(field_, [p])
                    parts.items.append(parts.loads[c.name])
                    if c.approach == "travel":
                        # a quarter element edge of probe travel at most (smooth = 1 % edge)
                        parts.approaches[c.name] = TravelApproach(
                            point_boundary(p, skip=(1, 1, 0)), parts.loads[c.name], 3 * p + 2, axis=2,
                            max_travel=25.0 * smooth, **PLATE_APPROACH)
                else:
                    parts.boundaries[f"{c.name}:z"] = point_boundary(p, skip=(1, 1, 0))
            else:
                item = RigidPlaneContact(field_, geo.plantar, p, **kw)
                parts.boundaries[c.name] = point_boundary(p)
            parts.symmetric = parts.symmetric and (c.friction == 0 or c.symmetric_tangent)
            parts.facets[c.name] = mesh0.surface_sets["plantar"]
        elif isinstance(c, Cast):
            surf, dorsal, up = casts[c.name]
            item = RigidSurfaceContact(field_, dorsal, geo.points[c.name], surf, friction=c.friction, multiplier=k,
                                       multiplier_tangential=k, name=c.name, smoothing=smooth,
                                       small_sliding=c.small_sliding and c.friction == 0)
            parts.boundaries[c.name] = point_boundary(geo.points[c.name])
            parts.symmetric = parts.symmetric and c.friction == 0
            parts.facets[c.name] = up
        else:  # FoamMat
            _, top, bottom, slaves = geo.mat
            item = NodeToSurfaceContact(field_, slaves, top, friction=c.friction, multiplier=k, name=c.name,
                                        elastic_slip=5 * smooth if c.elastic_slip == "auto" else c.elastic_slip,
                                        reselect_before_accepting=c.reselect, border_only=c.border_rule)
            parts.boundaries[f"{c.name}:bottom"] = fem.Boundary(u0, mask=np.isin(idx, bottom))
            parts.symmetric = parts.symmetric and c.friction == 0
            parts.facets[c.name] = mesh0.surface_sets["plantar"]
        parts.contacts[c.name] = item
        parts.items.append(item)


def _bones_and_joints(model: Model, geo: _Geometry, bodies: TissueBodies, penalties: Penalties, rigid: dict,
                      parts: _Parts) -> None:
    """Stage 6: the midfoot and the bones (exact poses, or the joint chain)."""
    import felupe as fem

    field_ = bodies.field
    u0 = field_[0]
    idx = np.arange(geo.mesh.n_points)
    ref = geo.points["midfoot"]
    if model.midfoot == "fixed":
        # the proximal cut face is clamped, except bone nodes on it (they follow their bone)
        prox_soft = np.setdiff1d(geo.proximal, np.flatnonzero(geo.is_bone))
        parts.boundaries["midfoot"] = fem.Boundary(u0, mask=np.isin(idx, np.union1d(prox_soft, [ref])))
    if model.bones == "poses":
        # a node shared by two bones (a coarse mesh closing a joint gap) follows the bone the
        # joint chain gives it (chain_bones), so that prescribing a free run's own poses
        # reproduces that run; a bone with no node of its own moves with its neighbour
        own = chain_bones(geo.bone_nodes, geo.mesh.n_points)
        for b in list(geo.bone_nodes):
            geo.bone_nodes[b] = own.get(b, np.zeros(0, np.int64))
        for b, nodes in own.items():
            parts.bone_bcs[b] = fem.Boundary(u0, mask=np.isin(idx, nodes), value=np.zeros(3 * len(nodes)))
        parts.boundaries.update({f"bone:{b}": bc for b, bc in parts.bone_bcs.items()})
        return
    if model.midfoot == "free":
        parts.loads["midfoot"] = fem.PointLoad(field_, [ref])
        parts.items.append(parts.loads["midfoot"])
        mat = next((c for c in model.contacts if isinstance(c, FoamMat)), None)
        if mat is not None and mat.approach == "travel":
            # the footprint on the soft mat forms by travel (FoamMat.approach); the foot
            # sinks by a fraction of the thickness, so a quarter of it bounds the probe. The
            # probe is converged fully (tolerance None): on the mat's friction a probe stopped
            # at 1 % of the load ends the step 0.07 mm lower (small foot, 30 N), a path effect
            parts.approaches[mat.name] = TravelApproach(
                fem.Boundary(u0, mask=idx == ref, skip=(1, 1, 0)), parts.loads["midfoot"], 3 * ref + 2, axis=2,
                max_travel=0.25 * mat.thickness, tolerance=None)
        floor = next((c for c in model.contacts if isinstance(c, Floor)), None)
        if mat is None and floor is not None and floor.approach == "travel":
            # the foot is lowered onto the rigid floor by travel (Floor.approach): probes of a
            # quarter plantar element edge at first, doubled after easy ones, each sized from
            # the tangent where the last ended, until half the vertical GRF is carried
            parts.approaches[floor.name] = TravelApproach(
                fem.Boundary(u0, mask=idx == ref, skip=(1, 1, 0)), parts.loads["midfoot"], 3 * ref + 2, axis=2,
                max_travel=0.25 * _plantar_edge(model.mesh), **FLOOR_APPROACH)
        if _sliding_unresisted(model):
            # on a frictionless flat floor with no horizontal load nothing resists the foot's
            # sideways translation: a zero-stiffness mode, exactly singular once the bones are
            # eliminated (Newton then lets the foot drift). Holding it changes nothing in the
            # equilibrium: the floor's forces are vertical, so the hold's reaction is zero.
            parts.boundaries["midfoot:horizontal"] = fem.Boundary(u0, mask=idx == ref, skip=(0, 0, 1))
            parts.notes.append("midfoot: horizontal translation held (frictionless floor, no horizontal GRF: "
                               "nothing else resists it; its reaction is zero at equilibrium)")
    jp = [geo.points[f"joint:{j.name}"] for j in geo.joints]
    if model.rigid_method() == "penalty":
        if penalties.bones is None:
            raise ValueError("rigid_bones='penalty' needs a bone penalty; the given penalties have none "
                             "(they come from a model with eliminated bones)")
        parts.chain = RigidChain(field_, rigid, geo.joints, ref, jp, multiplier=penalties.bones)
    else:
        # exact rigid bones: the bones' nodes leave the system (master-slave elimination)
        parts.chain = RigidChain(field_, rigid, geo.joints, ref, jp, multiplier=None)
        parts.reduction = RigidElimination(parts.chain)
    parts.items.append(parts.chain)
    for j in geo.joints:
        p = geo.points[f"joint:{j.name}"]
        if model.moment_controls(j.name):
            parts.loads[f"joint:{j.name}"] = fem.PointLoad(field_, [p])
            parts.items.append(parts.loads[f"joint:{j.name}"])
        else:
            parts.boundaries[f"joint:{j.name}"] = fem.Boundary(u0, mask=idx == p, skip=(0, 1, 1))


def _sliding_unresisted(model: Model) -> bool:
    """True if the foot stands on frictionless rigid floors only and no step has a horizontal
    GRF: then its horizontal translation has neither stiffness nor load."""
    supports = [c for c in model.contacts if not isinstance(c, Cast)]
    if not supports or not all(isinstance(c, Floor) and c.friction == 0 for c in supports):
        return False
    return all(s.grf is None or not np.any(s.grf_xyz()[:2]) for s in model.steps)


def _steps(model: Model, geo: _Geometry, parts: _Parts) -> list[RampStep]:
    """Stage 7: one ramp step per load step."""
    steps = []
    for index, s in enumerate(model.steps):
        ramp = {}
        for c in model.contacts:
            if isinstance(c, Plate):
                if c.control == "force":
                    ramp[parts.loads[c.name]] = [0.0, 0.0, float(s.plate_force)]
                else:
                    ramp[parts.boundaries[f"{c.name}:z"]] = float(s.plate_travel)
        if "midfoot" in parts.loads:
            ramp[parts.loads["midfoot"]] = (-s.grf_xyz(lateral_y(model.mesh))).tolist()
        for j in geo.joints:
            if model.moment_controls(j.name):
                ramp[parts.loads[f"joint:{j.name}"]] = [float(s.joint_moments.get(j.name, 0.0)), 0.0, 0.0]
            else:
                ramp[parts.boundaries[f"joint:{j.name}"]] = float(s.joint_angles.get(j.name, 0.0))
        for b, pose in s.bone_poses.items():
            if b not in parts.bone_bcs:  # no node of its own: its neighbour's pose moves it
                continue
            centre = pose.centre
            if centre is None:
                key = f"{b}_base_centre" if b.startswith("MT") else f"MTH{b[2:]}_centre"
                centre = geo.mesh.landmarks.get(key, geo.mesh.points[geo.bone_nodes[b]].mean(axis=0))
            u = rigid_displacements(geo.mesh.points[geo.bone_nodes[b]], pose.rotation, centre, pose.translation)
            ramp[parts.bone_bcs[b]] = u.ravel()
        # the first step forms the plate contact: probe by travel (Plate.approach)
        approach = next(iter(parts.approaches.values()), None) if index == 0 else None
        steps.append(RampStep(s.name, ramp, increments=s.increments, grow=s.grow, approach=approach))
    return steps


def compile(model: Model, penalties: Penalties | None = None) -> Problem:  # noqa: A001 - the verb of the seam
    """Compile ``model`` into a :class:`Problem` (see the module docstring).

    Parameters
    ----------
    model : Model
    penalties : Penalties or None
        Absolute penalty stiffnesses to use instead of those of the model's own materials
        (e.g. ``other.penalties``, to compare with a :meth:`Problem.with_materials` of it).
    """
    check(model)
    materials = {t: resolve_material(m) for t, m in model.materials.items()}
    if "bone" in materials and not materials["bone"].is_rigid:
        raise ValueError("the bone material must be Rigid")
    materials.setdefault("bone", resolve_material("bone"))
    notes: list = []
    geo = _geometry(model, materials, notes)
    bodies = TissueBodies(geo.mesh, materials)
    excluded = np.union1d(geo.proximal, np.flatnonzero(geo.is_bone))
    casts = {c.name: cast_contact_geometry(model.mesh, c, excluded, notes) for c in model.contacts
             if isinstance(c, Cast)}
    rigid = _rigid_bodies(model, geo, notes) if model.bones == "joints" else {}
    if penalties is None:
        penalties = _penalties(model, geo, bodies, {k: v[1] for k, v in casts.items()}, rigid)
    parts = _Parts(items=list(bodies.items), notes=notes)
    _contacts(model, geo, bodies, penalties, casts, parts)
    _bones_and_joints(model, geo, bodies, penalties, rigid, parts)
    steps = _steps(model, geo, parts)
    problem = Problem(
        model=model, mesh=geo.mesh, bodies=bodies, materials=materials, items=parts.items,
        boundaries=parts.boundaries, steps=steps, contacts=parts.contacts, facets=parts.facets, loads=parts.loads,
        chain=parts.chain, reduction=parts.reduction, points=geo.points, bone_nodes=geo.bone_nodes,
        n_foot_points=geo.n_foot,
        penalties=penalties, symmetric=parts.symmetric, notes=notes + list(bodies.notes),
    )
    problem.capture_initial()
    return problem
