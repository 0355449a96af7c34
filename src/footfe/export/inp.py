"""Abaqus input deck (``.inp``) of a complete footfe scenario model (mm, N, MPa, s).

:func:`export_model` turns a :class:`footfe.model.spec.Model` into an :class:`InpDeck`:

* the mesh (nodes, one element block per tissue and bone, node sets, element-face
  surfaces) through :func:`footfe.mesh.write_mesh`; node ``i + 1`` is mesh point ``i``,
  the foam mat's nodes follow the foot's;
* materials: Ogden ``*HYPERELASTIC, OGDEN, N=n`` (``mu_i, alpha_i, D_i``), neo-Hooke
  ``*HYPERELASTIC, NEO HOOKE`` (``C10 = mu / 2, D1``), hyperfoam ``*HYPERFOAM, N=n``
  (``mu_i, alpha_i, nu_i`` with ``nu_i = beta_i / (1 + 2 beta_i)``), all in the Abaqus
  convention footfe uses; bones and the rigid tools get an elastic placeholder (their
  nodes are rigid-body constrained, the stiffness never acts);
* every bone a ``*RIGID BODY`` with a reference node at its joint centre (MT base centre,
  MTH centre; else the bone's centroid), posed per step by ``*BOUNDARY`` on it;
* the plate a rigid disk (one layer of hexahedra on the plate diameter, ``*RIGID BODY``
  with a reference node at its centre; force control: ``*CLOAD`` in ``z``, the plate's
  ``x, y`` and rotations held; displacement control: ``*BOUNDARY`` in ``z``); the cast
  and the floor fixed rigid surfaces (one layer of hexahedra, all nodes held: the cast is
  the footfe offset surface of the dorsal skin, extruded outwards); the foam mat its
  hyperfoam elements, bottom held;
* a ``*CONTACT PAIR`` per contact (slave: the skin facets of footfe's contact nodes,
  master: the tool's face), linear penalty ``*SURFACE BEHAVIOR`` and Coulomb
  ``*FRICTION`` with the model's coefficients;
* the midfoot boundary (the soft nodes of the proximal cut clamped) and one
  ``*STEP, NLGEOM`` per :class:`~footfe.model.spec.LoadStep`.

Dialects (``dialect=``; see ``docs/calculix.md``):

============================  ============================  ===============================
feature                       ``"abaqus"``                   ``"calculix"``
============================  ============================  ===============================
soft-tissue element           C3D8H (hybrid, as the study)   C3D8 (CalculiX has no hybrid
                                                             elements; C3D8I is closer to
                                                             footfe on well-shaped meshes
                                                             but fails on the phantom's)
rigid body nodes / rotations  ``TIE NSET=``; REF NODE dofs   ``NSET=``; a separate
                              4-6                            ``ROT NODE`` (dofs 1-3)
tangential stiffness          ``*FRICTION, ELASTIC SLIP=``   ``*FRICTION`` data ``mu,
                                                             stick slope``
contact output                ``*CONTACT PRINT`` CSTRESS     ``*CONTACT PRINT`` CSTR,
                                                             ``*CONTACT FILE``
============================  ============================  ===============================

Only what footfe's MRI-type models hold is exported: ``bones="poses"``, ``midfoot=
"fixed"`` (a joint chain or a free midfoot raises ValueError).

Example
-------
>>> from footfe.materials import get
>>> print("\\n".join(material_lines("FAT", get("fat"))))
*MATERIAL, NAME=FAT
*HYPERELASTIC, OGDEN, N=1
0.00073, 17.97, 6.993
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..materials.models import Hyperfoam, Material, NeoHooke, Ogden
from ..mesh.core import FootMesh
from ..mesh.io import write_mesh
from ..analysis.geometry import cast_contact_geometry, foot_nodes
from ..analysis.mat_shapes import mat_mesh_with, plug_material
from ..analysis.problem import resolve_material
from ..model.kinematics import rigid_displacements
from ..model.spec import Cast, Floor, FoamMat, Model, Plate
from ..solve.items import tributary_areas
from .tools import ToolWriter, data_lines, disk_quads, fmt_number, mean_edge, rect_quads, vertex_normals

__all__ = ["DIALECTS", "InpDeck", "export_model", "write_inp", "material_lines"]

#: Supported deck dialects.
DIALECTS = ("abaqus", "calculix")
_SOFT_ELEMENT = {"abaqus": "C3D8H", "calculix": "C3D8"}
#: Young's modulus (MPa) of the placeholder material of rigid parts (never strained).
RIGID_PLACEHOLDER_E = 1.0e5


def material_lines(name: str, material: Material) -> list[str]:
    """``*MATERIAL`` block of a footfe material (Abaqus convention; MPa, 1/MPa).

    Rigid materials get an elastic placeholder (``E = 1e5 MPa``, ``nu = 0.3``)."""
    out = [f"*MATERIAL, NAME={name}"]
    if isinstance(material, Ogden):
        n = material.order
        D = list(material.D) + [0.0] * (n - len(material.D))
        out.append(f"*HYPERELASTIC, OGDEN, N={n}")
        vals = [v for pair in zip(material.mu, material.alpha) for v in pair] + D[:n]
        out += data_lines(vals)
    elif isinstance(material, NeoHooke):
        out += ["*HYPERELASTIC, NEO HOOKE", ", ".join([fmt_number(material.mu / 2), fmt_number(material.D)])]
    elif isinstance(material, Hyperfoam):
        out.append(f"*HYPERFOAM, N={material.order}")
        vals = [v for pair in zip(material.mu, material.alpha) for v in pair] + list(material.nu_terms)
        out += data_lines(vals)
    elif material.is_rigid:
        out += ["*ELASTIC", f"{fmt_number(RIGID_PLACEHOLDER_E)}, 0.3"]
    else:
        raise ValueError(f"material {name!r}: {type(material).__name__} cannot be exported")
    return out


@dataclass
class InpDeck:
    """An exported deck and the ids a reader of its results needs (1-based node ids).

    Attributes
    ----------
    text : the deck
    dialect : ``"abaqus"`` or ``"calculix"``
    n_points : nodes ``1..n_points`` are the model mesh's points (foot, then foam mat)
    ref_nodes : name -> reference node (``"plate"``, ``"bone:MT1"``, ...)
    node_sets : name -> node ids of the sets printed per step (``N_PLATE_REF``,
        ``N_CAST``, ``N_MIDFOOT``, ``N_BONES_REF``: the reference nodes of the posed bones,
        whose reactions the bones carry, ...)
    slaves : contact name -> slave node ids (the skin nodes in contact pairs)
    slave_facets : contact name -> the slave surface's facets (0-based mesh point ids)
    contact_slope : contact name -> penalty slope (MPa/mm)
    steps : step names
    notes : modelling choices made while exporting
    """

    text: str
    dialect: str
    n_points: int
    ref_nodes: dict = field(default_factory=dict)
    node_sets: dict = field(default_factory=dict)
    slaves: dict = field(default_factory=dict)
    contact_slope: dict = field(default_factory=dict)
    slave_facets: dict = field(default_factory=dict)
    steps: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def write(self, path) -> Path:
        """Write the deck to ``path`` (a ``.inp`` file)."""
        path = Path(path)
        path.write_text(self.text)
        return path


def _young(m: Material) -> float:
    mu, K = m.mu0, m.K0
    return 3 * mu if np.isinf(K) else 9 * K * mu / (3 * K + mu)


def _facet_ids(mesh, facets, nodes):
    """Facets of the slave surface: those whose nodes are all contact nodes."""
    keep = np.isin(np.asarray(facets), nodes).all(axis=1)
    return np.asarray(facets)[keep]


def _slope(mesh, materials, facets, penalty, k_node=None):
    """Penalty slope (MPa/mm) of a contact pair. With ``k_node`` (N/mm, footfe's nodal
    penalty of that contact): ``k_node`` over the mean tributary area of the slave nodes,
    so that both codes penetrate alike; without: ``penalty`` times the mean initial Young's
    modulus of the tissue under the facets over their mean edge length."""
    if k_node is not None:
        nodes = np.unique(facets)
        return float(k_node) / float(tributary_areas(mesh.points, facets, mesh.n_points)[nodes].mean())
    nodes = np.unique(facets)
    touch = np.isin(mesh.cells, nodes).any(axis=1)
    E = [_young(materials[t]) for t in mesh.tissue[touch] if not materials[t].is_rigid]
    return penalty * float(np.mean(E)) / mean_edge(mesh.points, facets)


def _footfe_penalties(model, problem=None) -> dict:
    """footfe's nodal penalty (N/mm) of each contact of ``model``, as the compiled problem
    records it (the tissue stiffness at compile time times the contact's factor); from
    ``problem`` when given (the compile of ``model``: a second compile costs as much as the
    first, ~8 s at 26k)."""
    if problem is None:
        from ..analysis import compile

        problem = compile(model)
    elif getattr(problem, "model", None) is not model:
        raise ValueError("export_model: problem must be the compiled Problem of this model "
                         "(footfe.analysis.compile(model))")
    return dict(problem.penalties.contacts)


def export_model(model: Model, dialect: str = "abaqus", *, soft_element: str | None = None,
                 contact_type: str = "node to surface", tool_thickness: float = 1.0,
                 stick_slope_ratio: float = 0.01, penalty: str = "footfe",
                 field_output: bool = True, problem=None) -> InpDeck:
    """The deck of ``model`` (see the module docstring).

    Parameters
    ----------
    model : Model with a 3-D FootMesh (standard sets ``plantar``, ``proximal``; ``dorsal``
        with a cast)
    dialect : ``"abaqus"`` (runs as is in Abaqus/Standard) or ``"calculix"`` (runs in
        CalculiX ``ccx`` 2.20)
    soft_element : element type of the soft tissues (default C3D8H in Abaqus, C3D8 in
        CalculiX; ``"C3D8I"`` (incompatible modes) is the nearest to footfe's
        mean-dilatation hexahedron on well-shaped meshes, full-integration C3D8 locks
        somewhat on the nearly incompressible tissues, but C3D8I does not converge on the
        phantom's distorted hexahedra)
    contact_type : ``"node to surface"`` (as footfe: skin nodes against the tool's face)
        or ``"surface to surface"``
    tool_thickness : mm, thickness of the plate / cast / floor element layer
    stick_slope_ratio : CalculiX stick slope over the normal penalty slope
    penalty : ``"footfe"`` (default: footfe's nodal penalty of each contact, from the
        built problem, over the mean tributary area) or ``"estimate"`` (the contact's
        penalty factor times E0 / h, no FE assembly)
    field_output : write the displacement field (and contact stresses) per increment
    problem : the :class:`~footfe.analysis.Problem` compiled from ``model``, if the caller
        has it: ``penalty="footfe"`` then takes the penalties from it instead of compiling
        ``model`` again
    """
    if dialect not in DIALECTS:
        raise ValueError(f"dialect must be one of {DIALECTS}, got {dialect!r}")
    if contact_type not in ("node to surface", "surface to surface"):
        raise ValueError(f"contact_type must be 'node to surface' or 'surface to surface', got {contact_type!r}")
    mesh0 = model.mesh
    if not isinstance(mesh0, FootMesh) or mesh0.dim != 3:
        raise ValueError("Model.mesh must be a 3-D FootMesh")
    for name in ("plantar", "proximal"):
        if name not in mesh0.node_sets:
            raise ValueError(f"Model.mesh has no node set {name!r} (run footfe.mesh standard sets)")
    if model.bones != "poses" or model.midfoot != "fixed":
        raise ValueError("only models with bones='poses' and midfoot='fixed' (the MRI scenario) can be "
                         "exported; joint chains and a free midfoot have no deck equivalent yet")
    if not model.steps:
        raise ValueError("Model.steps is empty")
    if penalty not in ("footfe", "estimate"):
        raise ValueError(f"penalty must be 'footfe' or 'estimate', got {penalty!r}")
    ccx = dialect == "calculix"
    soft_element = soft_element or _SOFT_ELEMENT[dialect]
    materials = {t: resolve_material(m) for t, m in model.materials.items()}
    materials.setdefault("bone", resolve_material("bone"))
    notes: list[str] = []

    # ---- mesh: foot (+ mat)
    fn = foot_nodes(mesh0)  # the node sets of footfe's compile: bones, cut, contact candidates
    bone_nodes, is_bone, proximal, plantar = fn.bone_nodes, fn.is_bone, fn.proximal, fn.plantar
    bones = list(bone_nodes)
    zmin = float(mesh0.points[plantar, 2].min())
    points, cells = [mesh0.points], [mesh0.cells]
    tissue, bone = [mesh0.tissue], [mesh0.bone]
    mats = [c for c in model.contacts if isinstance(c, FoamMat)]
    if len(mats) > 1:
        raise ValueError("at most one FoamMat")
    mat_top = mat_bottom = None
    if mats:
        spec = mats[0]
        m = mat_mesh_with(mesh0, spec, zmin, fn.mat_contact)
        mp, mc, mtop, mbottom = m.points, m.cells, m.top, m.bottom
        n0 = mesh0.n_points
        mat_cells = np.flatnonzero(np.isin(mc[:, 4:8], mtop).all(axis=1)) + mesh0.n_cells
        mat_top, mat_bottom = mat_cells, mbottom + n0
        points.append(mp)
        cells.append(mc + n0)
        tissue.append(m.tissue)
        bone.append(np.full(len(mc), ""))
        materials.setdefault("mat", resolve_material(spec.material))
        if spec.plug is not None:
            materials.setdefault("mat_plug", plug_material(materials["mat"], spec.plug))
    missing = sorted(set(np.concatenate(tissue)) - set(materials))
    if missing:
        raise ValueError(f"no material given for tissue(s) {missing}")
    plain = re.compile(r"[A-Za-z][A-Za-z0-9_]*$")
    node_sets = {k: v for k, v in mesh0.node_sets.items() if plain.match(k)}
    surface_sets = {}
    facets_plantar = np.asarray(mesh0.surface_sets["plantar"])
    mesh = FootMesh(np.vstack(points), np.vstack(cells), np.concatenate(tissue), np.concatenate(bone),
                    node_sets=node_sets, surface_sets=surface_sets, landmarks=dict(mesh0.landmarks))
    w = ToolWriter(mesh.n_points, mesh.n_cells)
    ref_nodes: dict[str, int] = {}
    rot_nodes: dict[str, int] = {}
    printed: dict[str, np.ndarray] = {}
    slaves: dict[str, np.ndarray] = {}
    slopes: dict[str, float] = {}
    slave_facets: dict[str, np.ndarray] = {}
    model_lines: list[str] = []
    fixed: list[str] = []   # *BOUNDARY lines of the model data

    def ref_node(name, xyz):
        ref_nodes[name] = int(w.add_nodes(np.asarray(xyz, float)[None])[0])
        if ccx:
            rot_nodes[name] = int(w.add_nodes(np.asarray(xyz, float)[None])[0])
        return ref_nodes[name]

    def rigid_body(name, set_name, kind):
        r = ref_nodes[name]
        if ccx:
            return [f"*RIGID BODY, {kind}={set_name}, REF NODE={r}, ROT NODE={rot_nodes[name]}"]
        return [f"*RIGID BODY, REF NODE={r}, " + ("TIE NSET" if kind == "NSET" else "ELSET") + f"={set_name}"]

    def hold_rotations(name):
        if ccx:
            return [f"{rot_nodes[name]}, 1, 3"]
        return [f"{ref_nodes[name]}, 4, 6"]

    def interaction(name, spec_friction, slope, elastic_slip):
        lines = [f"*SURFACE INTERACTION, NAME=I_{name}", "*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR"]
        lines.append(fmt_number(slope) if not ccx else f"{fmt_number(slope)}, {fmt_number(slope * 1e-7)}")
        if spec_friction > 0:
            if ccx:
                lines += ["*FRICTION", f"{fmt_number(spec_friction)}, {fmt_number(stick_slope_ratio * slope)}"]
            else:
                lines += [f"*FRICTION, ELASTIC SLIP={fmt_number(elastic_slip)}", fmt_number(spec_friction)]
        return lines

    def pair(name, slave, master, small_sliding=False):
        ctype = contact_type.upper()
        opt = ", SMALL SLIDING" if small_sliding and contact_type == "node to surface" else ""
        return [f"*CONTACT PAIR, INTERACTION=I_{name}, TYPE={ctype}{opt}", f"{slave}, {master}"]

    def slave_surface(name, facets):
        surface_sets[f"S_{name.upper()}"] = facets
        slaves[name] = np.unique(facets) + 1
        slave_facets[name] = facets

    h_skin = mean_edge(mesh0.points, facets_plantar)
    k_nodes = _footfe_penalties(model, problem) if penalty == "footfe" else {}

    def plantar_contact(c, nodes=plantar):
        """The pair of a tool under the foot: the plantar contact facets (of ``nodes``) on its master."""
        up = c.name.upper()
        fac = _facet_ids(mesh0, facets_plantar, nodes)
        slave_surface(c.name, fac)
        slopes[c.name] = _slope(mesh, materials, fac, c.penalty, k_nodes.get(c.name))
        auto = getattr(c, "elastic_slip", "auto")
        slip = 0.05 * h_skin if auto == "auto" else (auto or 0.005 * h_skin)
        model_lines.extend(interaction(up, c.friction, slopes[c.name], slip) + pair(up, f"S_{up}", f"M_{up}"))

    centre_xy = mesh0.points[plantar, :2].mean(axis=0)
    for c in model.contacts:
        up = c.name.upper()
        if isinstance(c, Plate):
            cxy = centre_xy if c.centre_xy is None else np.asarray(c.centre_xy, float)
            inside = np.linalg.norm(mesh0.points[plantar, :2] - cxy, axis=1) <= c.diameter / 2
            z = (mesh0.points[plantar[inside], 2].min() if np.any(inside) else zmin) + c.overlap
            dpts, dq = disk_quads([cxy[0], cxy[1], z], c.diameter / 2, max(2 * h_skin, c.diameter / 60))
            eids, _ = w.add_slab(f"T_{up}", dpts, dq, np.tile([0.0, 0.0, -1.0], (len(dpts), 1)), tool_thickness)
            # the slab's S1 face (the quad side) faces +z, towards the foot
            w.surface(f"M_{up}", eids, 1)
            r = ref_node(c.name, [cxy[0], cxy[1], z])
            w.nset(f"N_{up}_REF", [r])
            printed[f"N_{up}_REF"] = np.array([r])
            model_lines += rigid_body(c.name, f"T_{up}", "ELSET")
            fixed += [f"{r}, 1, 2"] + hold_rotations(c.name)
            plantar_contact(c)
        elif isinstance(c, Floor):
            lo = mesh0.points[plantar, :2].min(axis=0) - 10.0
            hi = mesh0.points[plantar, :2].max(axis=0) + 10.0
            fpts, fq = rect_quads(lo, hi, zmin + c.overlap, max(2 * h_skin, 2.0))
            eids, nids = w.add_slab(f"T_{up}", fpts, fq, np.tile([0.0, 0.0, -1.0], (len(fpts), 1)), tool_thickness)
            w.surface(f"M_{up}", eids, 1)
            w.nset(f"N_{up}", nids)
            printed[f"N_{up}"] = nids
            fixed.append(f"N_{up}, 1, 3")
            plantar_contact(c)
        elif isinstance(c, Cast):
            surf, dorsal, upq = cast_contact_geometry(mesh0, c, np.union1d(proximal, np.flatnonzero(is_bone)), notes)
            # wedges on the cast's triangles (a smoothed quad can be non-convex)
            normals = -vertex_normals(surf.vertices, surf.faces)  # away from the foot
            eids, nids = w.add_slab(f"T_{up}", surf.vertices, surf.faces, normals, tool_thickness)
            w.surface(f"M_{up}", eids, 1)
            w.nset(f"N_{up}", nids)
            printed[f"N_{up}"] = nids
            fixed.append(f"N_{up}, 1, 3")
            fac = _facet_ids(mesh0, upq, dorsal)
            slave_surface(c.name, fac)
            slopes[c.name] = _slope(mesh, materials, fac, c.penalty, k_nodes.get(c.name))
            model_lines += interaction(up, c.friction, slopes[c.name], 0.05 * h_skin)
            model_lines += pair(up, f"S_{up}", f"M_{up}", small_sliding=c.small_sliding)
        elif isinstance(c, FoamMat):
            w.surface(f"M_{up}", mat_top + 1, 2)
            w.nset(f"N_{up}_BOTTOM", mat_bottom + 1)
            printed[f"N_{up}_BOTTOM"] = mat_bottom + 1
            fixed.append(f"N_{up}_BOTTOM, 1, 3")
            plantar_contact(c, fn.mat_contact)  # the skin compile puts in the mat's contact
    # ---- bones: rigid bodies on their nodes (a node shared by two bones goes with the first)
    taken = np.zeros(mesh0.n_points, dtype=bool)
    bone_centre = {}
    for b in sorted(bone_nodes, key=lambda name: (not name.startswith("MT"), name)):
        nodes = bone_nodes[b][~taken[bone_nodes[b]]]
        if len(nodes) == 0:
            notes.append(f"{b}: all its nodes belong to another bone, which carries it (its poses are not exported)")
            continue
        if len(nodes) < len(bone_nodes[b]):
            notes.append(f"{b}: {len(bone_nodes[b]) - len(nodes)} nodes shared with another bone go with that bone")
        taken[nodes] = True
        key = f"{b}_base_centre" if b.startswith("MT") else f"MTH{b[2:]}_centre"
        bone_centre[b] = np.asarray(mesh0.landmarks.get(key, mesh0.points[nodes].mean(axis=0)), float)
        ref_node(f"bone:{b}", bone_centre[b])
        w.nset(f"RB_{b}", nodes + 1)
        model_lines += rigid_body(f"bone:{b}", f"RB_{b}", "NSET")
    bone_refs = [ref_nodes[f"bone:{b}"] for b in bone_centre]
    if bone_refs:
        w.nset("N_BONES_REF", bone_refs)
        printed["N_BONES_REF"] = np.array(bone_refs)
    # ---- midfoot: the soft nodes of the proximal cut clamped
    prox_soft = np.setdiff1d(proximal, np.flatnonzero(is_bone))
    w.nset("N_MIDFOOT", prox_soft + 1)
    printed["N_MIDFOOT"] = prox_soft + 1
    fixed.append("N_MIDFOOT, 1, 3")

    # ---- mesh text through the mesh writer, element types per block
    with tempfile.TemporaryDirectory() as tmp:
        mesh.surface_sets = {k: v for k, v in surface_sets.items()}
        mesh_text = write_mesh(mesh, Path(tmp) / "mesh.inp", hybrid=False).read_text().splitlines()[2:]

    def etype(line):
        m = re.match(r"\*ELEMENT, TYPE=C3D8, ELSET=(\S+)$", line)
        if not m:
            return line
        name = m.group(1).strip('"')
        soft = name in materials and not materials[name].is_rigid and name not in ("mat", "mat_plug")
        return f"*ELEMENT, TYPE={soft_element if soft else 'C3D8'}, ELSET={m.group(1)}"

    mesh_text = [etype(line) for line in mesh_text]
    k0 = mesh_text.index("*NODE") + 1
    for k in range(k0, k0 + mesh.n_points):  # the mesh writer's coordinates at full repr length
        i, *xyz = mesh_text[k].split(",")
        mesh_text[k] = f"{i}, " + ", ".join(fmt_number(v) for v in xyz)
    sections = []
    groups = dict.fromkeys((b or t) for t, b in zip(mesh.tissue, mesh.bone))
    for g in groups:
        mname = "BONE" if g in bones else g.upper()
        sections.append(f"*SOLID SECTION, ELSET={g}, MATERIAL={mname}")
    tools = [f"T_{c.name.upper()}" for c in model.contacts if not isinstance(c, FoamMat)]
    sections += [f"*SOLID SECTION, ELSET={t}, MATERIAL=RIGID_TOOL" for t in tools]
    mat_lines = []
    for t in dict.fromkeys(mesh.tissue):
        if t != "bone":
            mat_lines += material_lines(t.upper(), materials[t])
    mat_lines += material_lines("BONE", materials["bone"]) + material_lines("RIGID_TOOL", materials["bone"])

    # ---- steps
    step_lines: list[str] = []
    names = []
    for s in model.steps:
        names.append(s.name)
        inc = max(1, int(s.increments))
        dt = 1.0 / inc
        step_lines += [f"** step {s.name}", "*STEP, NLGEOM, INC=1000", "*STATIC",
                       f"{fmt_number(dt)}, 1.0, {fmt_number(dt * 1e-4)}, {fmt_number(1.0 if s.grow else dt)}"]
        cload, bnd = [], []
        for c in model.contacts:
            if isinstance(c, Plate):
                r = ref_nodes[c.name]
                if c.control == "force":
                    if s.plate_force is None:
                        raise ValueError(f"step {s.name!r}: force-controlled plate needs plate_force (N)")
                    cload.append(f"{r}, 3, {fmt_number(s.plate_force)}")
                else:
                    if s.plate_travel is None:
                        raise ValueError(f"step {s.name!r}: displacement-controlled plate needs plate_travel (mm)")
                    bnd.append(f"{r}, 3, 3, {fmt_number(s.plate_travel)}")
        for b in bone_centre:
            pose = s.bone_poses.get(b)
            rot = np.zeros(3) if pose is None else np.asarray(pose.rotation, float)
            if pose is None:
                u = np.zeros(3)
            else:
                centre = bone_centre[b] if pose.centre is None else np.asarray(pose.centre, float)
                u = rigid_displacements(bone_centre[b][None], rot, centre, pose.translation)[0]
            r = ref_nodes[f"bone:{b}"]
            bnd += [f"{r}, {k + 1}, {k + 1}, {fmt_number(u[k])}" for k in range(3)]
            rn, off = (rot_nodes[f"bone:{b}"], 1) if ccx else (r, 4)
            bnd += [f"{rn}, {k + off}, {k + off}, {fmt_number(rot[k])}" for k in range(3)]
        unknown = set(s.bone_poses) - set(bone_nodes)
        if unknown:
            raise ValueError(f"step {s.name!r}: no posed bone {sorted(unknown)}; the mesh has bones {sorted(bone_nodes)}")
        if cload:
            step_lines += ["*CLOAD"] + cload
        if bnd:
            step_lines += ["*BOUNDARY"] + bnd
        for nset, ids in printed.items():
            if len(ids) == 1:
                step_lines += [f"*NODE PRINT, NSET={nset}", "U, RF"]
            else:  # reaction totals only: these sets hold thousands of nodes
                step_lines += [f"*NODE PRINT, NSET={nset}, TOTALS={'ONLY' if ccx else 'YES'}", "RF"]
        if field_output:
            if ccx:
                step_lines += ["*NODE FILE", "U, RF", "*CONTACT FILE", "CDIS, CSTR",
                               "*CONTACT PRINT", "CSTR"]
            else:
                step_lines += ["*OUTPUT, FIELD, VARIABLE=PRESELECT", "*CONTACT OUTPUT", "CSTRESS, CDISP"]
        step_lines.append("*END STEP")

    head = ["*HEADING", f"footfe scenario deck ({dialect} dialect; units mm, N, MPa, s)"]
    head += [f"** footfe: {n}" for n in notes]
    head += [f"** node {v}: reference node of {k}" for k, v in ref_nodes.items()]
    if ccx:
        head += [f"** node {v}: rotation node of {k}" for k, v in rot_nodes.items()]
    lines = head + mesh_text + ["*NODE"] + w.nodes + w.elements + w.sets + mat_lines + sections + model_lines
    lines += ["*BOUNDARY"] + fixed + step_lines
    return InpDeck("\n".join(lines) + "\n", dialect, mesh.n_points, ref_nodes, printed, slaves, slopes, slave_facets,
                   names, notes)


def write_inp(model: Model, path, dialect: str = "abaqus", **kwargs) -> InpDeck:
    """Export ``model`` (:func:`export_model`) and write the deck to ``path``."""
    deck = export_model(model, dialect, **kwargs)
    deck.write(path)
    return deck
