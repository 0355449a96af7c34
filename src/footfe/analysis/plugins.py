"""Job plugins: field collector, VTU writer, summary / results writer, checkpoint-resume,
warm start (mm, N, MPa).

* :class:`FieldCollector` -- element stresses and strains (see
  :mod:`footfe.analysis.results`) and per contact the nodal pressure and shear, kept in
  each :class:`StepRecord`.
* :class:`VTUWriter` -- one VTU file per step for ParaView: point data ``displacement``,
  nodal von Mises / pressure / strain, ``contact_pressure`` and ``contact_shear`` (MPa,
  summed over contacts, and per contact); cell data ``tissue_id`` with the names as field
  data (``tissue:skin`` = 0, ...), ``rigid`` (1 for bone cells, whose stresses are written
  as 0, not NaN), the element fields.
* :class:`SummaryWriter` -- ``summary.json`` (+ ``results.npz`` when fields were
  collected) when the run completes; on a failure a ``summary.json`` with ``"status":
  "failed"``, the reason and the converged steps, so nothing looks complete.
* :class:`Checkpoint` -- after every converged step the solver state is saved under a
  hash of the model spec and solver options; a re-run of the same spec resumes after
  the last saved step and gives the state an uninterrupted run gives.
* :class:`WarmStart` -- start each step from given displacements (a nearby solution).
* :class:`ContinueFrom` -- take the first steps as converged in a solver state of another
  problem on the same unknowns (e.g. the same case with its joints held instead of
  moment-controlled): the unknowns and the contacts' friction anchors carry over.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import weakref
from pathlib import Path

import numpy as np

from ..solve.items import ContactOutput
from ..solve.results import evaluate, tissue_ids
from .job import Job, Plugin
from .results import CELL_FIELDS, ContactFields, RunResult, StepRecord

__all__ = ["Checkpoint", "ContinueFrom", "FieldCollector", "SummaryWriter", "VTUWriter", "WarmStart", "spec_hash"]


def contact_fields(problem) -> dict:
    """``{contact name: ContactFields}`` of the current state of ``problem``."""
    out = {}
    for name, item in problem.contacts.items():
        co = ContactOutput.from_contact(item, facets=problem.facets.get(name))
        out[name] = ContactFields.from_output(item.points, co)
    return out


#: the last step's evaluated fields per job, keyed by the step's record (a new object
#: every step of every run), so FieldCollector and VTUWriter evaluate the stresses of a
#: step once between them; weak, so a finished job's fields go with it
_EVALUATED: "weakref.WeakKeyDictionary[Job, tuple[StepRecord, object]]" = weakref.WeakKeyDictionary()


def _fields_of_step(job: Job, record: StepRecord):
    hit = _EVALUATED.get(job)
    if hit is None or hit[0] is not record:
        hit = _EVALUATED[job] = (record, evaluate(job.problem.bodies))
    return hit[1]


class FieldCollector(Plugin):
    """Keep the element fields and contact fields of every step in its record."""

    def step(self, job: Job, index: int, record: StepRecord) -> None:
        res = _fields_of_step(job, record)
        record.cell = {k: np.asarray(res.cell[k]) for k in CELL_FIELDS}
        record.contacts = contact_fields(job.problem)


class VTUWriter(Plugin):
    """Write ``<out_dir>/<prefix>_<i>_<step>.vtu`` after every step (see module docstring)."""

    def __init__(self, out_dir, prefix: str = "step"):
        self.out_dir = Path(out_dir)
        self.prefix = prefix

    def step(self, job: Job, index: int, record: StepRecord) -> None:
        import meshio

        p = job.problem
        mesh = p.mesh
        self.out_dir.mkdir(parents=True, exist_ok=True)
        res = _fields_of_step(job, record)
        contacts = record.contacts or contact_fields(p)
        rigid = ~np.isfinite(res.cell["von_mises"])
        cell_data = {"tissue_id": [tissue_ids(mesh.tissue)], "rigid": [rigid.astype(np.int8)]}
        for k, v in res.cell.items():
            v = np.where(np.isfinite(v), v, 0.0)
            cell_data[k] = [v.reshape(len(v), -1) if v.ndim > 1 else v]
        point_data = {"displacement": res.u}
        for k in ("von_mises", "pressure", "max_nominal_strain"):
            v = res.node[k]
            point_data[k] = np.where(np.isfinite(v), v, 0.0)
        total_p, total_s = np.zeros(mesh.n_points), np.zeros(mesh.n_points)
        for name, cf in contacts.items():
            cp, cs = np.zeros(mesh.n_points), np.zeros(mesh.n_points)
            cp[cf.nodes], cs[cf.nodes] = cf.pressure, cf.shear
            point_data[f"contact_pressure:{name}"], point_data[f"contact_shear:{name}"] = cp, cs
            total_p += cp
            total_s += cs
        point_data["contact_pressure"], point_data["contact_shear"] = total_p, total_s
        names = list(dict.fromkeys(mesh.tissue.tolist()))
        ids = tissue_ids(mesh.tissue)
        names = {t: int(ids[np.flatnonzero(mesh.tissue == t)[0]]) for t in names}
        path = self.out_dir / f"{self.prefix}_{index + 1}_{record.name}.vtu"
        try:
            meshio.Mesh(mesh.points, [(mesh.cell_type, mesh.cells)], point_data=point_data,
                        cell_data=cell_data).write(str(path), file_format="vtu")
            _add_field_data(path, {f"tissue:{t}": i for t, i in names.items()})
        except OSError as exc:
            raise ValueError(f"cannot write VTU file {path}: {exc}") from None
        job.files.append(str(path))


def _add_field_data(path: Path, values: dict) -> None:
    """Insert integer ``FieldData`` arrays into a VTU file (meshio 5 writes none): the
    tissue names with their ids, shown by ParaView's information panel."""
    arrays = "".join(f'<DataArray type="Int32" Name="{k}" NumberOfTuples="1" format="ascii">{int(v)}</DataArray>'
                     for k, v in values.items())
    text = path.read_text()
    tag = "<UnstructuredGrid>"
    if tag not in text:
        raise OSError(f"unexpected VTU layout in {path}")
    path.write_text(text.replace(tag, f"{tag}<FieldData>{arrays}</FieldData>", 1))


class SummaryWriter(Plugin):
    """``summary.json`` (and ``results.npz``) into ``out_dir``; a failed run gets a
    ``summary.json`` of status "failed" (see module docstring)."""

    def __init__(self, out_dir):
        self.out_dir = Path(out_dir)

    def finish(self, job: Job, result: RunResult) -> None:
        result.save(self.out_dir)

    def fail(self, job: Job, exc: BaseException) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        partial = RunResult(list(job.records), {}, list(job.files), 0.0, status="failed")
        partial.info = {"reason": str(exc), "error": type(exc).__name__,
                        "converged_steps": [r.name for r in job.records]}
        partial.write_json(self.out_dir / "summary.json")
        stale = self.out_dir / "results.npz"
        if stale.exists():
            stale.unlink()


def _hash_update(h, obj) -> None:
    """Feed a spec object into a hash deterministically (arrays by bytes, dicts sorted)."""
    if isinstance(obj, np.ndarray):
        h.update(str((obj.dtype.str, obj.shape)).encode())
        h.update(np.ascontiguousarray(obj).tobytes() if obj.dtype != object else repr(obj.tolist()).encode())
    elif isinstance(obj, dict):
        for k in sorted(obj, key=repr):
            h.update(repr(k).encode())
            _hash_update(h, obj[k])
    elif isinstance(obj, (list, tuple)):
        h.update(f"[{len(obj)}".encode())
        for v in obj:
            _hash_update(h, v)
    elif hasattr(obj, "__dataclass_fields__"):
        h.update(type(obj).__name__.encode())
        _hash_update(h, {k: getattr(obj, k) for k in obj.__dataclass_fields__})
    else:
        h.update(repr(obj).encode())


def spec_hash(problem, options: dict | None = None) -> str:
    """SHA-256 (hex, 16 characters) of what determines a run: the model spec (mesh arrays,
    materials, contacts, bones, steps, solver dict), the penalties and the solver options."""
    h = hashlib.sha256()
    m = problem.model
    mesh = m.mesh
    _hash_update(h, {"points": mesh.points, "cells": mesh.cells, "tissue": mesh.tissue.astype(str),
                     "bone": mesh.bone.astype(str), "node_sets": dict(mesh.node_sets),
                     "surface_sets": dict(mesh.surface_sets), "landmarks": {k: np.asarray(v) for k, v in mesh.landmarks.items()}})
    _hash_update(h, [problem.materials, m.contacts, m.midfoot, m.bones, m.moment_controlled, m.bone_penalty, m.steps,
                     dict(m.solver), problem.penalties.to_dict(), dict(options or {})])
    return h.hexdigest()[:16]


class Checkpoint(Plugin):
    """Save the state after every converged step in ``<folder>/<hash>/step_<i>.pkl`` and
    resume from the last one (see module docstring). Files are written atomically, so a
    run killed while writing leaves the previous checkpoint intact."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.dir = None

    def start(self, job: Job) -> None:
        self.dir = self.folder / spec_hash(job.problem, job.options)
        self.dir.mkdir(parents=True, exist_ok=True)

    def _path(self, i: int) -> Path:
        return self.dir / f"step_{i}.pkl"

    def resume(self, job: Job):
        n = len(job.problem.steps)
        last = -1
        while last + 1 < n and self._path(last + 1).is_file():
            last += 1
        if last < 0:
            return None
        records = []
        state = None
        for i in range(last + 1):
            try:
                with open(self._path(i), "rb") as fh:
                    saved = pickle.load(fh)
            except (OSError, pickle.UnpicklingError, EOFError) as exc:
                raise ValueError(f"checkpoint {self._path(i)} is unreadable ({exc}); delete it to start over") from None
            records.append(saved["record"])
            state = saved["state"]
        return last + 1, state, records

    def step(self, job: Job, index: int, record: StepRecord) -> None:
        path = self._path(index)
        tmp = path.with_name(path.name + ".part")
        with open(tmp, "wb") as fh:
            pickle.dump({"state": job.solver.state(), "record": record}, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)


class WarmStart(Plugin):
    """Start each step from given nodal displacements (a list of (npoints, 3) arrays, one
    per step, None to skip a step), e.g. the steps of a :class:`RunResult` of a nearby
    parameter set: :meth:`from_result`.

    The step then continues from that state: its prescribed values (joint angles, bone
    poses, travels) are ramped from those the displacements hold to the step's own, its
    loads are applied in full (they are taken to be those the displacements carry), and
    the first increment is the whole change; a cutback shortens the change, never
    restarting from rest. Only if that continuation fails (or the displacements invert an
    element of this problem) is the step solved cold, from rest; the run's
    ``solver["timings"]["warm_start_failed"]`` then counts it."""

    def __init__(self, displacements):
        self.displacements = list(displacements)

    @classmethod
    def from_result(cls, result: RunResult) -> "WarmStart":
        """Warm start from every step of ``result``."""
        return cls([s.u for s in result.steps])

    def guess(self, job: Job, index: int):
        if index >= len(self.displacements) or self.displacements[index] is None:
            return None
        u = np.asarray(self.displacements[index], dtype=float)
        if u.shape != job.problem.field[0].values.shape:
            raise ValueError(f"warm start of step {index + 1}: displacements of shape {u.shape}, the problem has "
                             f"{job.problem.field[0].values.shape}")
        return u.ravel()


class ContinueFrom(Plugin):
    """Take the first ``steps`` steps as converged in ``state`` (a
    :meth:`footfe.solve.Solver.state` of another problem with the same unknowns, e.g.
    ``job.solver.state()`` after its run) and solve the rest from there.

    Unlike :class:`WarmStart` (displacements only) this carries every item's internal
    state, above all the friction anchors of the contacts: a frictional support restarted
    from displacements alone has lost its tangential forces and starts far from balance.
    The items that keep a state are matched in order; the two problems must have the same
    ones (they may differ in loads and boundaries, e.g. a joint held by its angle in one
    and loaded by a moment in the other). The last increment is not carried (the next step
    ramps other loads, so it is no predictor). The run's result holds only the solved steps.

    Example
    -------
    The block pressed by a plate (N, mm): the 2 N step continued from a run of the 1 N step
    alone lands where the uninterrupted 1 N -> 2 N run does.

    >>> from footfe.analysis import Job, compile
    >>> from footfe.model.examples import plate_block_model
    >>> first = Job(compile(plate_block_model(loads=(1.0,))))
    >>> _ = first.run()
    >>> both = Job(compile(plate_block_model(loads=(1.0, 2.0)))).run()
    >>> rest = Job(compile(plate_block_model(loads=(1.0, 2.0))), [ContinueFrom(first.solver.state(), 1)]).run()
    >>> len(rest.steps), bool(np.abs(rest.steps[0].u - both.steps[1].u).max() < 1e-9)
    (1, True)
    """

    def __init__(self, state: dict, steps: int):
        if int(steps) < 1:
            raise ValueError(f"ContinueFrom needs at least one converged step, got {steps}")
        self.state, self.steps = state, int(steps)

    def resume(self, job: Job):
        if self.steps >= len(job.problem.steps):
            raise ValueError(f"ContinueFrom: {self.steps} converged steps leave none of the problem's "
                             f"{len(job.problem.steps)} to solve")
        x = np.asarray(self.state["x"], dtype=float)
        if x.shape != (job.solver.ndof,):
            raise ValueError(f"ContinueFrom: the state has {x.size} unknowns, the problem {job.solver.ndof}")
        saved = [c for c in self.state["items"] if c is not None]
        keeps = [hasattr(item, "checkpoint") for item in job.solver.items]
        if len(saved) != sum(keeps):
            raise ValueError(f"ContinueFrom: the state has {len(saved)} items with an internal state, "
                             f"the problem {sum(keeps)}")
        it = iter(saved)
        items = [next(it) if keep else None for keep in keeps]
        return self.steps, {"x": x, "items": items}, []
