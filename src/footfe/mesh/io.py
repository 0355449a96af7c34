"""Mesh import / export: Abaqus ``.inp`` (own reader / writer) and VTU, XDMF, Gmsh via meshio.

All into and out of the same :class:`~footfe.mesh.core.FootMesh` (units mm), so a mesh
made elsewhere (TrueGrid, Gmsh) can replace the generated one.

Abaqus ``.inp`` (hand-written because meshio's Abaqus reader drops element sets per
element block, surfaces and quoted set names, and cannot name the line of an error):

* ``*NODE``; ``*ELEMENT, TYPE=C3D8H|C3D8|CPE4H|CPE4, ELSET=<tissue or bone id>`` (one
  block per tissue / bone, element ids = cell index + 1); ``*ELSET, ELSET=bone`` (all
  bones); ``*NSET, NSET=<node set>``; ``*SURFACE, TYPE=ELEMENT, NAME=<surface set>``
  with ``element, S<k>`` lines (Abaqus face numbering); landmarks as comment lines
  ``** footfe landmark NAME x y z``. Set names with characters other than letters,
  digits and ``_`` are written in double quotes (``"bone:MT2"``).
* Reading accepts any C3D8* / CPE4* / CPS4* model, ``GENERATE`` sets, sets of sets and
  continuation lines; each element's tissue comes from the element sets whose name is a
  tissue (``skin fat muscle toe bone``) or bone id (``MT1`` ..), case-insensitive, or from
  ``tissue_map`` (``{"FATPAD": "fat", "MET2": "MT2"}``). Cells with negative volume are
  re-ordered to positive orientation.

meshio formats (``.vtu``, ``.xdmf``, ``.msh``): cell data ``footfe:tissue`` (index into
:data:`footfe.anatomy.TISSUES`) and ``footfe:bone`` (0 = none, k = ``BONES[k-1]``);
node sets as point data ``nset:<name>`` (0/1); surface sets as an extra facet block with
0/1 cell data ``sset:<name>`` (VTU, XDMF) or as Gmsh physical groups (written as MSH 2.2); landmarks are kept
only in ``.inp`` (meshio does not write field data to VTU / XDMF). A Gmsh mesh made elsewhere
is read through its physical names (matched like Abaqus element sets). 2D meshes are
stored with points ``(x, 0, z)``.

Errors in a file raise :class:`MeshFormatError` (a ``ValueError``) with one line naming
the file, the line and the keyword.

Example
-------
>>> import numpy as np, tempfile, os
>>> from footfe.mesh import FootMesh, read_mesh, write_mesh
>>> pts = np.array([[0,0,0],[1,0,0],[1,1,0],[0,1,0],[0,0,1],[1,0,1],[1,1,1],[0,1,1.]])
>>> m = FootMesh(pts, np.arange(8)[None], tissue=["fat"], node_sets={"plantar": [0, 1, 2, 3]})
>>> path = os.path.join(tempfile.mkdtemp(), "cube.inp")
>>> _ = write_mesh(m, path)
>>> r = read_mesh(path)
>>> r.tissue.tolist(), r.node_sets["plantar"].tolist()
(['fat'], [0, 1, 2, 3])
"""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np

from ..anatomy import BONES, TISSUES
from .core import FootMesh
from .quality import cell_volumes
from .topology import all_facets, facet_keys

#: footfe local facet index -> Abaqus face id (hexahedron: -z,+z,-y,+y,-x,+x; quad edges).
_HEX_TO_ABQ = np.array([1, 2, 3, 5, 6, 4])
_QUAD_TO_ABQ = np.array([1, 2, 3, 4])
#: mesh file suffix -> format name (what :func:`read_mesh` / :func:`write_mesh` take)
MESH_FORMATS = {".inp": "abaqus", ".vtu": "vtu", ".xdmf": "xdmf", ".xmf": "xdmf", ".msh": "gmsh"}
_FORMATS = MESH_FORMATS


class MeshFormatError(ValueError):
    """A mesh file that cannot be read; the message names the file, line and keyword."""


def _fmt_of(path: Path, fmt: str | None) -> str:
    if fmt is not None:
        if fmt not in set(_FORMATS.values()):
            raise ValueError(f"unknown mesh format {fmt!r}; use one of {sorted(set(_FORMATS.values()))}")
        return fmt
    try:
        return _FORMATS[path.suffix.lower()]
    except KeyError:
        raise ValueError(f"{path}: unknown mesh file type {path.suffix!r}; use {sorted(_FORMATS)}") from None


def write_mesh(mesh: FootMesh, path, fmt: str | None = None, hybrid: bool = True) -> Path:
    """Write ``mesh`` to ``.inp`` / ``.vtu`` / ``.xdmf`` / ``.msh`` (chosen by suffix or ``fmt``).

    ``hybrid`` selects C3D8H / CPE4H (nearly incompressible tissue) instead of C3D8 / CPE4
    in Abaqus files.
    """
    path = Path(path)
    fmt = _fmt_of(path, fmt)
    if fmt == "abaqus":
        _write_inp(mesh, path, hybrid)
    else:
        _write_meshio(mesh, path, fmt)
    return path


def read_mesh(path, fmt: str | None = None, tissue_map: dict | None = None, standard_sets: bool = False) -> FootMesh:
    """Read a mesh file into a :class:`FootMesh`.

    Parameters
    ----------
    path : path-like
        ``.inp``, ``.vtu``, ``.xdmf`` or ``.msh`` file.
    tissue_map : dict, optional
        Extra element-set / physical-group name -> tissue name or bone id.
    standard_sets : bool
        Add the standard sets of :mod:`footfe.mesh.sets` that the file does not carry.
    """
    path = Path(path)
    fmt = _fmt_of(path, fmt)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: mesh file not found")
    mesh = _read_inp(path, tissue_map) if fmt == "abaqus" else _read_meshio(path, fmt, tissue_map)
    if standard_sets:
        from .sets import add_standard_sets

        missing = FootMesh(mesh.points, mesh.cells, mesh.tissue, mesh.bone, mesh.cell_type)
        add_standard_sets(missing)
        for k, v in missing.node_sets.items():
            mesh.node_sets.setdefault(k, v)
        for k, v in missing.surface_sets.items():
            mesh.surface_sets.setdefault(k, v)
        for k, v in missing.landmarks.items():
            mesh.landmarks.setdefault(k, v)
    return mesh


# ---------------------------------------------------------------------- helpers
def _facet_owners(mesh: FootMesh, facets: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(cell, local face) of each facet of a surface set."""
    allf, owner, local = all_facets(mesh.cells, mesh.cell_type)
    keys = facet_keys(allf)
    want = facet_keys(facets)
    kv = np.ascontiguousarray(keys).view([("", keys.dtype)] * keys.shape[1]).ravel()
    wv = np.ascontiguousarray(want).view([("", want.dtype)] * want.shape[1]).ravel()
    order = np.argsort(kv)
    pos = np.searchsorted(kv[order], wv)
    pos = np.minimum(pos, len(order) - 1)
    hit = kv[order][pos] == wv
    if not hit.all():
        raise ValueError(f"surface set {name!r}: {np.sum(~hit)} facet(s) are not faces of any cell")
    i = order[pos]
    return owner[i], local[i]


def _tissue_codes(mesh: FootMesh) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([TISSUES.index(x) for x in mesh.tissue], dtype=np.int32)
    b = np.array([0 if not x else BONES.index(x) + 1 for x in mesh.bone], dtype=np.int32)
    return t, b


def _classify(names: list[str], tissue_map: dict | None) -> dict[str, tuple[str, str]]:
    """Set name -> (tissue, bone) for names that denote a tissue or bone."""
    lut = {t.lower(): (t, "") for t in TISSUES}
    lut.update({b.lower(): ("bone", b) for b in BONES})
    for k, v in (tissue_map or {}).items():
        if v in TISSUES:
            lut[str(k).lower()] = (v, "")
        elif v in BONES:
            lut[str(k).lower()] = ("bone", v)
        else:
            raise ValueError(f"tissue_map: {k!r} -> {v!r} is neither a tissue {TISSUES} nor a bone id")
    return {n: lut[n.lower()] for n in names if n.lower() in lut}


def _fix_orientation(points, cells, cell_type):
    vol = cell_volumes(points, cells, cell_type)
    neg = vol < 0
    if neg.any():
        perm = [4, 5, 6, 7, 0, 1, 2, 3] if cell_type == "hexahedron" else [0, 3, 2, 1]
        cells = cells.copy()
        cells[neg] = cells[neg][:, perm]
    return cells


# ---------------------------------------------------------------------- Abaqus
def _q(name: str) -> str:
    return name if re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name) else f'"{name}"'


def _id_lines(ids: np.ndarray, per_line: int = 16) -> list[str]:
    ids = np.asarray(ids) + 1
    return [", ".join(str(v) for v in ids[i: i + per_line]) for i in range(0, len(ids), per_line)]


def _write_inp(mesh: FootMesh, path: Path, hybrid: bool) -> None:
    hexa = mesh.cell_type == "hexahedron"
    etype = ("C3D8" if hexa else "CPE4") + ("H" if hybrid else "")
    out = ["*HEADING", "footfe mesh (units mm, N, MPa, s)"]
    for k, v in mesh.landmarks.items():
        out.append(f"** footfe landmark {k} " + " ".join(repr(float(c)) for c in v))
    out.append("*NODE")
    out += [f"{i + 1}, " + ", ".join(repr(float(c)) for c in p) for i, p in enumerate(mesh.points)]
    groups = {}
    for i, (t, b) in enumerate(zip(mesh.tissue, mesh.bone)):
        groups.setdefault(b or t, []).append(i)
    for name, idx in groups.items():
        out.append(f"*ELEMENT, TYPE={etype}, ELSET={_q(name)}")
        out += [f"{i + 1}, " + ", ".join(str(n + 1) for n in mesh.cells[i]) for i in idx]
    bones = np.flatnonzero(mesh.tissue == "bone")
    if len(bones) and any(b for b in groups if b in BONES):
        out.append("*ELSET, ELSET=bone")
        out += _id_lines(bones)
    for k, v in mesh.node_sets.items():
        out.append(f"*NSET, NSET={_q(k)}")
        out += _id_lines(np.asarray(v))
    table = _HEX_TO_ABQ if hexa else _QUAD_TO_ABQ
    for k, v in mesh.surface_sets.items():
        out.append(f"*SURFACE, TYPE=ELEMENT, NAME={_q(k)}")
        if len(v):
            cell, local = _facet_owners(mesh, np.asarray(v), k)
            out += [f"{c + 1}, S{table[f]}" for c, f in zip(cell, local)]
    path.write_text("\n".join(out) + "\n")


def _params(line: str) -> tuple[str, dict[str, str]]:
    parts = []
    cur, quoted = "", False
    for ch in line:
        if ch == '"':
            quoted = not quoted
        if ch == "," and not quoted:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    key = parts[0].strip().upper()
    params = {}
    for p in parts[1:]:
        if "=" in p:
            a, b = p.split("=", 1)
            params[a.strip().upper()] = b.strip().strip('"')
        elif p.strip():
            params[p.strip().upper()] = ""
    return key, params


def _read_inp(path: Path, tissue_map: dict | None) -> FootMesh:
    text = path.read_text(errors="replace").splitlines()
    nodes: dict[int, list[float]] = {}
    elems: dict[int, list[int]] = {}
    etypes: set[str] = set()
    elsets: dict[str, list] = {}
    nsets: dict[str, list] = {}
    surfaces: dict[str, list] = {}
    landmarks: dict[str, np.ndarray] = {}
    key, params, kline = None, {}, 0
    npe = 0
    pending: list[int] = []

    def err(lineno, msg):
        raise MeshFormatError(f"{path}:{lineno}: {key or 'file'}: {msg}")

    for lineno, raw in enumerate(text, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("**"):
            m = re.match(r"\*\*\s*footfe landmark\s+(\S+)\s+(.+)$", line)
            if m:
                try:
                    landmarks[m.group(1)] = np.array([float(v) for v in m.group(2).split()])
                except ValueError:
                    err(lineno, f"bad landmark line {line!r}")
            continue
        if line.startswith("*"):
            if pending:
                err(kline, "element connectivity ended early")
            key, params = _params(line[1:])
            key = "*" + key
            kline = lineno
            if key == "*ELEMENT":
                t = params.get("TYPE", "").upper()
                if t.startswith("C3D8"):
                    npe = 8
                elif t.startswith(("CPE4", "CPS4", "CAX4")):
                    npe = 4
                else:
                    err(lineno, f"element type {t or '(missing TYPE=)'} not supported; use C3D8* or CPE4*")
                etypes.add("hexahedron" if npe == 8 else "quad")
                if "ELSET" in params:
                    elsets.setdefault(params["ELSET"], [])
            elif key in ("*NSET", "*ELSET"):
                name = params.get(key[1:])
                if not name:
                    err(lineno, f"missing {key[1:]}= name")
                (nsets if key == "*NSET" else elsets).setdefault(name, [])
            elif key == "*SURFACE":
                if not params.get("NAME"):
                    err(lineno, "missing NAME=")
                if params.get("TYPE", "ELEMENT").upper() != "ELEMENT":
                    err(lineno, f"only TYPE=ELEMENT surfaces are supported, got {params['TYPE']}")
                surfaces.setdefault(params["NAME"], [])
            continue
        tokens = [t.strip() for t in line.split(",") if t.strip()]
        try:
            if key == "*NODE":
                if len(tokens) < 3:
                    err(lineno, f"expected 'id, x, y[, z]', got {line!r}")
                nodes[int(tokens[0])] = [float(v) for v in tokens[1:4]]
            elif key == "*ELEMENT":
                pending += [int(v) for v in tokens]
                if len(pending) > npe + 1:
                    err(lineno, f"expected an id and {npe} nodes, got {len(pending) - 1} nodes")
                if len(pending) == npe + 1 and not line.endswith(","):
                    elems[pending[0]] = pending[1:]
                    if "ELSET" in params:
                        elsets[params["ELSET"]].append(pending[0])
                    pending = []
                elif len(pending) == npe + 1:
                    elems[pending[0]] = pending[1:]
                    if "ELSET" in params:
                        elsets[params["ELSET"]].append(pending[0])
                    pending = []
            elif key in ("*NSET", "*ELSET"):
                target = nsets[params["NSET"]] if key == "*NSET" else elsets[params["ELSET"]]
                if "GENERATE" in params:
                    a, b, *c = (int(v) for v in tokens)
                    target += list(range(a, b + 1, c[0] if c else 1))
                else:
                    for t in tokens:
                        target.append(int(t) if re.fullmatch(r"[+-]?\d+", t) else t.strip('"'))
            elif key == "*SURFACE":
                if len(tokens) != 2 or not re.fullmatch(r"[Ss]\d", tokens[1]):
                    err(lineno, f"expected 'element, S<n>', got {line!r}")
                surfaces[params["NAME"]].append((tokens[0].strip('"'), int(tokens[1][1:])))
        except ValueError as exc:
            if isinstance(exc, MeshFormatError):
                raise
            err(lineno, f"cannot read numbers in {line!r}")
    if pending:
        err(kline, "element connectivity ended early")
    if not nodes:
        raise MeshFormatError(f"{path}: no *NODE data")
    if not elems:
        raise MeshFormatError(f"{path}: no *ELEMENT data of a supported type (C3D8*, CPE4*)")
    if len(etypes) > 1:
        raise MeshFormatError(f"{path}: *ELEMENT: mixes hexahedra and quads; footfe meshes hold one cell type")
    cell_type = etypes.pop()
    node_ids = np.array(sorted(nodes))
    dim = 3 if cell_type == "hexahedron" else 2
    pts = np.array([nodes[i] + [0.0] * (dim - len(nodes[i])) for i in node_ids])[:, :dim]
    nmap = {int(n): k for k, n in enumerate(node_ids)}
    elem_ids = np.array(sorted(elems))
    emap = {int(e): k for k, e in enumerate(elem_ids)}
    try:
        cells = np.array([[nmap[n] for n in elems[e]] for e in elem_ids], dtype=np.int64)
    except KeyError as exc:
        raise MeshFormatError(f"{path}: *ELEMENT: node {exc.args[0]} is used but never defined") from None

    def expand(sets, name, idmap, seen=()):
        out = []
        for v in sets[name]:
            if isinstance(v, str):
                if v not in sets or v in seen:
                    raise MeshFormatError(f"{path}: set {name!r} refers to unknown set {v!r}")
                out += expand(sets, v, idmap, seen + (name,))
            elif v in idmap:
                out.append(idmap[v])
            else:
                raise MeshFormatError(f"{path}: set {name!r} refers to undefined id {v}")
        return out

    tissue = np.full(len(cells), "", dtype=object)
    bone = np.full(len(cells), "", dtype=object)
    kind = _classify(list(elsets), tissue_map)
    for name in elsets:
        if name in kind:
            t, b = kind[name]
            idx = np.array(expand(elsets, name, emap), dtype=np.int64)
            if t == "bone" and not b:
                tissue[idx] = "bone"
            else:
                tissue[idx] = t
                if b:
                    bone[idx] = b
    if np.any(tissue == ""):
        raise MeshFormatError(
            f"{path}: {int(np.sum(tissue == ''))} element(s) belong to no tissue element set "
            f"(names {list(TISSUES) + list(BONES)}, or pass tissue_map)"
        )
    if np.any((tissue == "bone") & (bone == "")):
        bone[(tissue == "bone") & (bone == "")] = ""
    cells = _fix_orientation(pts, cells, cell_type)
    node_sets = {k: np.unique(expand(nsets, k, nmap)) for k in nsets}
    from .topology import faces_of

    table = faces_of(cell_type)
    to_local = {int(a): i for i, a in enumerate(_HEX_TO_ABQ if dim == 3 else _QUAD_TO_ABQ)}
    surface_sets = {}
    for k, items in surfaces.items():
        facets = []
        for e, s in items:
            ids = expand(elsets, e, emap) if not re.fullmatch(r"[+-]?\d+", e) else [emap.get(int(e), -1)]
            if -1 in ids or s not in to_local:
                raise MeshFormatError(f"{path}: *SURFACE {k!r}: bad element {e!r} or face S{s}")
            facets += [cells[i, table[to_local[s]]] for i in ids]
        surface_sets[k] = np.array(facets, dtype=np.int64).reshape(-1, table.shape[1])
    for k, v in landmarks.items():
        if v.shape != (dim,):
            raise MeshFormatError(f"{path}: landmark {k!r} has {v.size} coordinates, mesh is {dim}D")
    return FootMesh(pts, cells, tissue.astype(str), bone.astype(str), cell_type, node_sets, surface_sets, landmarks)


# ---------------------------------------------------------------------- meshio
def _write_meshio(mesh: FootMesh, path: Path, fmt: str) -> None:
    import meshio

    pts = mesh.points if mesh.dim == 3 else np.column_stack([mesh.points[:, 0], np.zeros(mesh.n_points), mesh.points[:, 1]])
    ftype = "quad" if mesh.dim == 3 else "line"
    t, b = _tissue_codes(mesh)
    point_data = {}
    for k, v in mesh.node_sets.items():
        ind = np.zeros(mesh.n_points, dtype=np.int32)
        ind[np.asarray(v)] = 1
        point_data[f"nset:{k}"] = ind
    if fmt == "gmsh":
        cells, phys, geom, field_data = [(mesh.cell_type, mesh.cells)], [], [], {}
        names = np.where(mesh.bone != "", mesh.bone, mesh.tissue)
        uniq = list(dict.fromkeys(names))
        tag = np.array([uniq.index(n) + 1 for n in names], dtype=np.int32)
        phys.append(tag)
        geom.append(tag)
        for n in uniq:
            field_data[n] = np.array([uniq.index(n) + 1, mesh.dim])
        for j, (k, v) in enumerate(mesh.surface_sets.items()):
            tag_k = len(uniq) + j + 1
            field_data[f"sset:{k}"] = np.array([tag_k, mesh.dim - 1])
            if not len(v):
                continue
            cells.append((ftype, np.asarray(v)))
            phys.append(np.full(len(v), tag_k, dtype=np.int32))
            geom.append(np.full(len(v), tag_k, dtype=np.int32))
            field_data[f"sset:{k}"] = np.array([tag_k, mesh.dim - 1])
        point_data = {k: v.astype(float) for k, v in point_data.items()}
        m = meshio.Mesh(pts, cells, point_data=point_data,
                        cell_data={"gmsh:physical": phys, "gmsh:geometrical": geom}, field_data=field_data)
        meshio.write(path, m, file_format="gmsh22", binary=True)  # ascii NodeData is broken with numpy 2
        return
    cells = [(mesh.cell_type, mesh.cells)]
    cell_data = {"footfe:tissue": [t], "footfe:bone": [b]}
    if mesh.surface_sets:
        allf = np.concatenate([np.asarray(v) for v in mesh.surface_sets.values()])
        if len(allf):
            _, first = np.unique(facet_keys(allf), axis=0, return_index=True)
            uf = allf[np.sort(first)]
            cells.append((ftype, uf))
            cell_data["footfe:tissue"].append(np.full(len(uf), -1, np.int32))
            cell_data["footfe:bone"].append(np.full(len(uf), -1, np.int32))
            ukeys = facet_keys(uf)
            for k, v in mesh.surface_sets.items():
                ind = np.zeros(len(uf), np.int32)
                if len(v):
                    vk = {tuple(r) for r in facet_keys(np.asarray(v)).tolist()}
                    ind[[tuple(r) in vk for r in ukeys.tolist()]] = 1
                cell_data[f"sset:{k}"] = [np.zeros(mesh.n_cells, np.int32), ind]
    meshio.write(path, meshio.Mesh(pts, cells, point_data=point_data, cell_data=cell_data),
                 file_format=fmt)


def _read_meshio(path: Path, fmt: str, tissue_map: dict | None) -> FootMesh:
    import meshio

    said = io.StringIO()
    try:
        # on a file its reader refuses, meshio prints the reason and calls sys.exit(1)
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            m = meshio.read(path, file_format=fmt)
    except (Exception, SystemExit) as exc:  # meshio raises many types; report one line
        why = " ".join(said.getvalue().split()) or f"{type(exc).__name__}: {exc}"
        raise MeshFormatError(f"{path}: not a readable {fmt} mesh ({why})") from None
    blocks = [(i, c) for i, c in enumerate(m.cells) if c.type in ("hexahedron", "quad")]
    vol_type = "hexahedron" if any(c.type == "hexahedron" for _, c in blocks) else "quad"
    vol = [(i, c) for i, c in blocks if c.type == vol_type]
    if not vol:
        raise MeshFormatError(f"{path}: no hexahedron or quad cells")
    dim = 3 if vol_type == "hexahedron" else 2
    ftype = "quad" if dim == 3 else "line"
    pts = np.asarray(m.points, float)
    if dim == 2:
        if pts.shape[1] == 2:
            pass
        elif np.allclose(pts[:, 1], 0.0) and not np.allclose(pts[:, 2], 0.0):
            pts = pts[:, [0, 2]]
        else:
            pts = pts[:, :2]
    cells = np.concatenate([c.data for _, c in vol]).astype(np.int64)
    cd = m.cell_data
    if "footfe:tissue" in cd:
        t = np.concatenate([np.asarray(cd["footfe:tissue"][i]).ravel() for i, _ in vol]).astype(int)
        b = np.concatenate([np.asarray(cd["footfe:bone"][i]).ravel() for i, _ in vol]).astype(int)
        if t.min() < 0 or t.max() >= len(TISSUES) or b.min() < 0 or b.max() > len(BONES):
            raise MeshFormatError(f"{path}: footfe:tissue / footfe:bone cell data out of range")
        tissue = np.array(TISSUES, dtype=object)[t]
        bone = np.array(("",) + BONES, dtype=object)[b]
    elif "gmsh:physical" in cd:
        names = {int(v[0]): k for k, v in m.field_data.items() if int(v[1]) == dim}
        kind = _classify(list(names.values()), tissue_map)
        tags = np.concatenate([np.asarray(cd["gmsh:physical"][i]).ravel() for i, _ in vol]).astype(int)
        tissue = np.full(len(cells), "", dtype=object)
        bone = np.full(len(cells), "", dtype=object)
        for tg, n in names.items():
            if n in kind:
                tissue[tags == tg], bone[tags == tg] = kind[n]
        if np.any(tissue == ""):
            raise MeshFormatError(
                f"{path}: {int(np.sum(tissue == ''))} cell(s) have no tissue physical group "
                f"(names {list(TISSUES) + list(BONES)}, or pass tissue_map)"
            )
    else:
        raise MeshFormatError(f"{path}: no tissue data (cell data footfe:tissue or Gmsh physical names)")
    cells = _fix_orientation(pts, cells, vol_type)
    node_sets = {k[5:]: np.flatnonzero(np.asarray(v).ravel() > 0) for k, v in m.point_data.items() if k.startswith("nset:")}
    surface_sets = {}
    fblocks = [(i, c) for i, c in enumerate(m.cells) if c.type == ftype]
    for k in cd:
        if k.startswith("sset:"):
            surface_sets[k[5:]] = np.concatenate(
                [c.data[np.asarray(cd[k][i]).ravel() > 0] for i, c in fblocks] or [np.zeros((0, 4 if dim == 3 else 2))]
            ).astype(np.int64)
    for k, v in m.field_data.items():
        if k.startswith("sset:") and "gmsh:physical" in cd:
            tg = int(v[0])
            parts = [c.data[np.asarray(cd["gmsh:physical"][i]).ravel() == tg] for i, c in fblocks]
            parts.append(np.zeros((0, 4 if dim == 3 else 2), dtype=np.int64))
            surface_sets[k[5:]] = np.concatenate(parts).astype(np.int64)
    landmarks = {k[9:]: np.asarray(v, float).ravel() for k, v in m.field_data.items() if k.startswith("landmark:")}
    return FootMesh(pts, cells, tissue.astype(str), bone.astype(str), vol_type, node_sets, surface_sets, landmarks)
