"""The study file: a TOML description of the whole study, checked before any work.

A study file has one table per stage, in the study's order (``[subject]``, ``[mesh]``,
``[gait]``, ``[mri_experiment]``, ``[identification]``, ``[bone_configuration]``,
``[gait_instant]``, ``[interventions]``, ``[sensitivity]``, ``[mesh_study]``) plus
``[study]`` (name; executor, workers, scheduler: where independent solves run, checked
with :func:`footfe.analysis.executor.check_executor` before any work). :data:`SCHEMA`
lists every key with its type, unit, default and meaning; :func:`default_text` writes it as a commented file (``footfe study
init``) and :func:`load_study` reads one (stdlib :mod:`tomllib`) and checks it whole:
an unknown table or key, a value of the wrong type or unit, or a missing input file
raises :class:`StudyFileError` with one line naming the key or the file.

Units are mm, N, MPa, s. A number is taken in the key's unit; a string ``"5 mm"`` must
name exactly that unit (``"0.5 cm"`` is refused, so nobody's centimetres become
millimetres silently). Relative paths are relative to the study file's folder.

Example
-------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> f = d / "study.toml"; _ = f.write_text(default_text())
>>> s = load_study(f)
>>> s["mesh"]["element_size"], s["mri_experiment"]["loads"]
(5.0, [75.0, 150.0, 225.0, 300.0])
>>> _ = f.write_text('[mesh]\\nelement_size = "5 cm"\\n')
>>> try:
...     load_study(f)
... except StudyFileError as e:
...     print(e)
study.toml: [mesh] element_size: unit 'cm' where mm is expected
"""

from __future__ import annotations

import copy
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..analysis.executor import EXECUTOR_KINDS, check_executor
from ..model.joints import JOINT_NAME

__all__ = ["SCHEMA", "Key", "StudyFileError", "default_text", "load_study", "study_from_text"]


class StudyFileError(ValueError):
    """A study file that cannot be run; the message is one line naming the key or file."""


@dataclass(frozen=True)
class Key:
    """One key of the study file.

    kind : "float", "int", "bool", "str", "path", "floats" (list of numbers), "paths"
    unit : unit of a number ("mm", "N", "MPa", "s"; "" for none)
    default : value when the key is left out (None: not given)
    doc : one line for the commented default file
    choices : allowed strings (kind "str")
    length : exact list length (kind "floats"; 0 = any, at least one)
    positive : numbers must be > 0
    """

    kind: str
    default: object
    doc: str
    unit: str = ""
    choices: tuple = ()
    length: int = 0
    positive: bool = False


NOT_AVAILABLE = "not available in this version of footfe: keep false"

#: Every table and key of a study file, in the study's order.
SCHEMA: dict[str, dict[str, Key]] = {
    "study": {
        "name": Key("str", "phantom study", "title of the report"),
        "executor": Key("str", "serial", "where independent FE solves (the sensitivity cases) run: 'serial' (this "
                        "process), 'processes' (local processes) or 'dask' (a dask.distributed cluster)",
                        choices=EXECUTOR_KINDS),
        "workers": Key("int", None, "local processes (processes, or dask without a scheduler); default: "
                       "the pool's choice, 2 for dask", positive=True),
        "scheduler": Key("str", None, "address of a running dask scheduler, e.g. 'tcp://host:8786' (executor = 'dask')"),
    },
    "subject": {
        "source": Key("str", "phantom", "'phantom' (the built-in forefoot) or 'files' (labels + image + optional mesh)",
                      choices=("phantom", "files")),
        "labels": Key("path", None, "label volume (NIfTI / NRRD; its JSON label table beside it), source = 'files'"),
        "image": Key("path", None, "MRI of the same grid as the labels (optional), source = 'files'"),
        "mesh": Key("path", None, "mesh file (Abaqus .inp / VTU) instead of meshing the labels (optional)"),
        "spacing": Key("floats", [2.0, 2.0, 2.0], "phantom voxel size (x, y, z)", unit="mm", length=3, positive=True),
        "seed": Key("int", 0, "noise seed of the synthetic MRI"),
    },
    "mesh": {
        "element_size": Key("float", 5.0, "target hexahedron edge; 5 mm is coarse (~2k cells), 1.8 mm the study's 40k",
                            unit="mm", positive=True),
    },
    "gait": {
        "source": Key("str", "study", "'study' (the published loading of subject 2) or 'files' (C3D trials below)",
                      choices=("study", "files")),
        "c3d": Key("paths", [], "C3D force-plate trials (first steps of one subject)"),
        "pressure": Key("paths", [], "plantar pressure file per trial, in trial order (optional)"),
        "footprint": Key("path", None, "a pressure picture / recording shown with its masks (e.g. MUN104.h5.zip)"),
        "side": Key("str", "right", "foot side", choices=("right", "left")),
        "threshold": Key("float", 20.0, "stance threshold", unit="N", positive=True),
    },
    "mri_experiment": {
        "enabled": Key("bool", True, "scenario A: the foot between the dorsal cast and the plate"),
        "loads": Key("floats", [75.0, 150.0, 225.0, 300.0], "plate force of each load level", unit="N", positive=True),
        "increments": Key("int", 8, "1 / size of the first increment of the first level", positive=True),
        "loaded_labels": Key("paths", [], "measured label volume under each load level, in level order (its JSON "
                             "label table beside it); default: the subject's images warped by the model"),
        "loaded_images": Key("paths", [], "measured MRI under each load level, on the grids of loaded_labels "
                             "(optional)"),
    },
    "identification": {
        "enabled": Key("bool", False, "the twin experiment on the phantom (truth: the study's final set); opt-in, "
                       "minutes at 8 mm elements and one tissue, much longer for all six parameters"),
        "method": Key("str", "gauss-newton", "gauss-newton (exact Jacobian), lbfgs, or study (the study's optimiser)",
                      choices=("gauss-newton", "lbfgs", "study")),
        "start": Key("str", "mean", "start set of all tissues: mean, stiff, soft or all",
                     choices=("mean", "stiff", "soft", "all")),
        "tissues": Key("str", "fat", "comma-separated tissues whose Ogden mu and alpha are identified "
                       "(of skin, fat, muscle)"),
        "max_evaluations": Key("int", 30, "objective evaluations per start at most", positive=True),
        "element_size": Key("float", None, "hexahedron edge of the twin's own phantom mesh (a coarser one makes each "
                            "evaluation cheaper); default: the subject's mesh", unit="mm", positive=True),
        "loads": Key("floats", None, "plate forces of the load levels the twin fits (each one of [mri_experiment] "
                     "loads); default: all of them", unit="N", positive=True),
    },
    "bone_configuration": {
        "enabled": Key("bool", False, "search the TMT / MTP angles that match measured mask peaks (Table 4.2); "
                       "opt-in: tens of solves"),
        "pressure": Key("path", None, "measured pressure recording at the peak-MTH instant (any format footfe gait "
                        "reads); none: the twin case at twin_angles"),
        "joints": Key("str", "TMT2,MTP1", "joints to adjust, comma separated ('' = every joint of the mesh)"),
        "twin_angles": Key("floats", [3.0, -4.0], "twin case: the known angles of the joints, in their order",
                           unit="deg"),
        "max_iterations": Key("int", 6, "trial steps of the search at most (each accepted one: one probe solve per "
                              "joint)", positive=True),
    },
    "gait_instant": {
        "enabled": Key("bool", True, "scenario B barefoot: GRF on the midfoot, TMT / MTP joints, rigid floor"),
        "grf": Key("floats", [11.0, 13.0, 485.0], "GRF (medio-lateral, antero-posterior, vertical) on the midfoot; "
                   "the study's 11, 13, 485 N", unit="N", length=3),
        "increments": Key("int", 5, "1 / size of the first increment", positive=True),
    },
    "interventions": {
        "enabled": Key("bool", False, "Table 4.5: barefoot on the floor vs the cases below on the 12.7 mm mat, at the "
                       "[gait_instant] GRF (one solve per case; opt-in: the mat solves take minutes)"),
        "cases": Key("str", "flat_mat", "comma-separated cases compared with barefoot: flat_mat, metatarsal_pad, "
                     "soft_plug, total_contact"),
        "plug_under": Key("str", "MTH2", "the metatarsal head over the soft plug",
                          choices=("MTH1", "MTH2", "MTH3", "MTH4", "MTH5")),
        "mat": Key("str", "poron", "the mat's hyperfoam set: the printed one or the corrected beta3 = -0.030",
                   choices=("poron", "poron_beta3_0.030")),
        "moments": Key("bool", False, "also solve each case with the joints moment-controlled at the barefoot "
                       "moments (the foot may adapt its posture on the mat)"),
    },
    "sensitivity": {
        "enabled": Key("bool", False, "Table 4.3: +10 % of mu and alpha of skin, fat, muscle and all three at the gait "
                       "instant (4 more solves; off by default to keep the demo short)"),
        "increase": Key("float", 10.0, "increase of mu and alpha in each case", unit="%", positive=True),
        "scenario": Key("str", "gait_instant", "the loading: 'gait_instant' (its table's GRF) or 'mri_experiment' "
                        "(its table's plate loads)", choices=("gait_instant", "mri_experiment")),
    },
    "mesh_study": {
        "enabled": Key("bool", True, "2D plane strain of the 2nd ray at several densities (Table 4.4)"),
        "densities": Key("floats", [1160.0, 3633.0], "distinct whole element counts of the section (the study's: "
                         "1160, 3633, 15066)", positive=True),
        "travel": Key("float", 3.95, "bone travel towards the floor (3.95 mm gives about the study's 9 N/mm)",
                      unit="mm", positive=True),
    },
}

_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z%^0-9/]*)\s*$")


def _where(file: str, table: str, key: str) -> str:
    return f"{file}: [{table}] {key}"


def _number(v, spec: Key, where: str) -> float:
    if isinstance(v, bool):
        raise StudyFileError(f"{where}: expected a number{' in ' + spec.unit if spec.unit else ''}, got {v!r}")
    if isinstance(v, str):
        m = _UNIT.match(v)
        if not m:
            raise StudyFileError(f"{where}: expected a number{' in ' + spec.unit if spec.unit else ''}, got {v!r}")
        unit = m.group(2)
        if unit != spec.unit:
            want = spec.unit or "no unit"
            raise StudyFileError(f"{where}: unit {unit or 'none'!r} where {want} is expected")
        v = float(m.group(1))
    if not isinstance(v, (int, float)):
        raise StudyFileError(f"{where}: expected a number{' in ' + spec.unit if spec.unit else ''}, got {v!r}")
    v = float(v)
    if spec.positive and not v > 0:
        raise StudyFileError(f"{where}: must be > 0, got {v:g}")
    return v


def _path(v, base: Path, where: str, must_exist: bool = True) -> Path:
    if not isinstance(v, str) or not v.strip():
        raise StudyFileError(f"{where}: expected a file path (string), got {v!r}")
    p = Path(v).expanduser()
    p = p if p.is_absolute() else base / p
    if must_exist and not p.exists():
        raise StudyFileError(f"{where}: file {v} does not exist (looked for {p})")
    return p


def _value(v, spec: Key, base: Path, where: str):
    k = spec.kind
    if k == "float":
        return _number(v, spec, where)
    if k == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise StudyFileError(f"{where}: expected a whole number, got {v!r}")
        if spec.positive and v <= 0:
            raise StudyFileError(f"{where}: must be > 0, got {v}")
        return int(v)
    if k == "bool":
        if not isinstance(v, bool):
            raise StudyFileError(f"{where}: expected true or false, got {v!r}")
        return v
    if k == "str":
        if not isinstance(v, str):
            raise StudyFileError(f"{where}: expected a string, got {v!r}")
        if spec.choices and v not in spec.choices:
            raise StudyFileError(f"{where}: {v!r} is not one of {', '.join(map(repr, spec.choices))}")
        return v
    if k == "path":
        return _path(v, base, where)
    if k in ("floats", "paths"):
        if not isinstance(v, list):
            raise StudyFileError(f"{where}: expected a list [..], got {v!r}")
        if k == "floats" and (not v or (spec.length and len(v) != spec.length)):
            n = f"{spec.length}" if spec.length else "at least one"
            raise StudyFileError(f"{where}: expected {n} numbers, got {len(v)}")
        item = Key("float", None, "", unit=spec.unit, positive=spec.positive)
        return [_number(x, item, where) if k == "floats" else _path(x, base, where) for x in v]
    raise AssertionError(k)


def _check_consistency(s: dict, file: str) -> None:
    sub, gait = s["subject"], s["gait"]
    if sub["source"] == "files" and sub["labels"] is None and sub["mesh"] is None:
        raise StudyFileError(f"{_where(file, 'subject', 'labels')}: source 'files' needs labels (or a mesh)")
    if sub["image"] is not None and sub["labels"] is None:
        raise StudyFileError(f"{_where(file, 'subject', 'image')}: an image needs the labels it goes with")
    if gait["source"] == "files" and not gait["c3d"]:
        raise StudyFileError(f"{_where(file, 'gait', 'c3d')}: source 'files' needs at least one C3D trial")
    if gait["pressure"] and len(gait["pressure"]) != len(gait["c3d"]):
        raise StudyFileError(f"{_where(file, 'gait', 'pressure')}: {len(gait['pressure'])} pressure files for "
                             f"{len(gait['c3d'])} C3D trials; give one per trial")
    mri = s["mri_experiment"]
    if mri["loaded_labels"] and len(mri["loaded_labels"]) != len(mri["loads"]):
        raise StudyFileError(f"{_where(file, 'mri_experiment', 'loaded_labels')}: {len(mri['loaded_labels'])} "
                             f"label volumes for {len(mri['loads'])} load levels; give one per level")
    if mri["loaded_labels"] and sub["source"] == "files" and sub["labels"] is None:
        raise StudyFileError(f"{_where(file, 'mri_experiment', 'loaded_labels')}: needs the subject's unloaded "
                             "labels ([subject] labels) as the reference")
    if mri["loaded_images"] and len(mri["loaded_images"]) != len(mri["loaded_labels"]):
        raise StudyFileError(f"{_where(file, 'mri_experiment', 'loaded_images')}: give one MRI per loaded label "
                             f"volume ({len(mri['loaded_labels'])}), got {len(mri['loaded_images'])}")
    if not s["gait_instant"]["grf"][2] > 0:
        raise StudyFileError(f"{_where(file, 'gait_instant', 'grf')}: the vertical GRF (third value) must be > 0 N")
    bc = s["bone_configuration"]
    names = [j.strip() for j in bc["joints"].split(",") if j.strip()]
    bad = [j for j in names if not JOINT_NAME.match(j)]
    if bad:
        raise StudyFileError(f"{_where(file, 'bone_configuration', 'joints')}: {', '.join(bad)} is not a joint; "
                             "joints are TMT1..TMT5 and MTP1..MTP5")
    if bc["pressure"] is None and names and len(bc["twin_angles"]) != len(names):
        raise StudyFileError(f"{_where(file, 'bone_configuration', 'twin_angles')}: {len(bc['twin_angles'])} angles "
                             f"for {len(names)} joints")
    ident = s["identification"]
    ts = [t.strip() for t in ident["tissues"].split(",") if t.strip()]
    if not ts or any(t not in ("skin", "fat", "muscle") for t in ts) or len(set(ts)) != len(ts):
        raise StudyFileError(f"{_where(file, 'identification', 'tissues')}: a comma-separated selection of skin, fat, "
                             f"muscle, got {ident['tissues']!r}")
    ident["tissues"] = ts
    if ident["loads"] is not None and any(f not in mri["loads"] for f in ident["loads"]):
        raise StudyFileError(f"{_where(file, 'identification', 'loads')}: each must be one of the [mri_experiment] "
                             f"loads ({', '.join(f'{f:g}' for f in mri['loads'])} N), got "
                             f"{', '.join(f'{f:g}' for f in ident['loads'])}")
    if ident["enabled"] and (sub["source"] != "phantom" or not s["mri_experiment"]["enabled"]):
        raise StudyFileError(f"{_where(file, 'identification', 'enabled')}: needs the phantom subject and the MRI "
                             f"experiment (loaded images of a subject cannot be given in this version)")
    from .interventions import parse_case_names

    try:
        s["interventions"]["cases"] = parse_case_names(s["interventions"]["cases"])
    except ValueError as exc:
        raise StudyFileError(f"{_where(file, 'interventions', 'cases')}: {exc}") from None
    counts = s["mesh_study"]["densities"]
    if any(c != int(c) or c < 50 for c in counts) or len(set(counts)) != len(counts):
        raise StudyFileError(f"{_where(file, 'mesh_study', 'densities')}: give distinct whole element counts >= 50, "
                             f"got {counts}")
    st = s["study"]
    try:
        check_executor(st["executor"], st["workers"], st["scheduler"])
    except ValueError as exc:
        key = "scheduler" if st["scheduler"] is not None and "scheduler" in str(exc) else "executor"
        raise StudyFileError(f"{_where(file, 'study', key)}: {exc}") from None
    for table, keys in SCHEMA.items():
        for key, spec in keys.items():
            if spec.doc == NOT_AVAILABLE and s[table][key]:
                raise StudyFileError(f"{_where(file, table, key)}: {NOT_AVAILABLE.split(':')[0]}")


def study_from_text(text: str, base=".", name: str = "study.toml") -> dict:
    """Check a study file's text; ``{table: {key: value}}`` with every default filled in
    and paths resolved against ``base`` (raises :class:`StudyFileError`)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyFileError(f"{name}: not valid TOML ({exc})") from None
    base = Path(base)
    out = {t: {k: copy.deepcopy(spec.default) for k, spec in keys.items()} for t, keys in SCHEMA.items()}
    for table, values in raw.items():
        if table not in SCHEMA:
            raise StudyFileError(f"{name}: unknown table [{table}] (tables: {', '.join(SCHEMA)})")
        if not isinstance(values, dict):
            raise StudyFileError(f"{name}: {table} must be a table [{table}], got {values!r}")
        for key, v in values.items():
            if key not in SCHEMA[table]:
                raise StudyFileError(f"{_where(name, table, key)}: unknown key (keys of [{table}]: "
                                     f"{', '.join(SCHEMA[table])})")
            out[table][key] = _value(v, SCHEMA[table][key], base, _where(name, table, key))
    _check_consistency(out, name)
    return out


def load_study(path) -> dict:
    """Read and check the study file at ``path`` (see :func:`study_from_text`)."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyFileError(f"study file {path} cannot be read ({exc.__class__.__name__})") from None
    return study_from_text(text, path.resolve().parent, path.name)


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def default_text(overrides: dict | None = None, notes: dict | None = None, header: str = "") -> str:
    """The default study file with a comment per key (``footfe study init``);
    ``overrides`` ``{table: {key: value}}`` replace defaults (keys left None are written
    commented out); ``notes`` ``{table: {key: text}}`` add a comment line above a key
    (e.g. why a demo runs at a smaller scale than the study); ``header`` is a comment
    paragraph after the file's first lines."""
    over = overrides or {}
    notes = notes or {}
    lines = ["# footfe study file (TOML). Units: mm, N, MPa, s. A number is in the key's unit;",
             '# a string such as "5 mm" must name that unit. Paths are relative to this file.',
             "# Run it with:  footfe study run THIS_FILE --out DIR", ""]
    if header:
        lines[-1:] = [f"# {line}".rstrip() for line in header.splitlines()] + [""]
    for table, keys in SCHEMA.items():
        lines.append(f"[{table}]")
        for key, spec in keys.items():
            v = over.get(table, {}).get(key, spec.default)
            unit = f" ({spec.unit})" if spec.unit else ""
            lines.append(f"# {spec.doc}{unit}")
            if key in notes.get(table, {}):
                lines.append(f"# >> {notes[table][key]}")
            lines.append(f"# {key} = \"...\"" if v is None else f"{key} = {_toml(v)}")
        lines.append("")
    return "\n".join(lines)
