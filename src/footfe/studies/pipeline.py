"""The study pipeline: a registry of stages run in the study's order, each cached on disk.

A *stage* is a function ``fn(ctx) -> dict`` registered with :func:`register_stage`
under a key (``"subject"``, ``"mri_experiment"``, ...). It reads its study-file tables
and the outputs of the stages it ``needs`` from the :class:`StageContext`, writes its
files into ``ctx.folder``, describes its report section with ``ctx.text`` /
``ctx.figure`` / ``ctx.table`` and returns a JSON-ready dict of outputs for later
stages. A stage that needs an analysis footfe does not have yet is registered with
``available=False``: its section says so and nothing runs.

Caching (``<out>/stages/<key>/``): before a stage runs, the hash of its inputs (the
stage's key and ``version``, its study-file tables, the hashes of the input files they
name, and the hashes of the stages it needs) is compared with the one in its
``done.json``. Equal: the stage is *cached* (its outputs are read back, nothing is
recomputed). Otherwise the stage runs: in a fresh folder, or, when ``attempt.json`` shows
an interrupted attempt with the same inputs, in the folder as that attempt left it (its
files are valid). ``done.json`` is written last (atomically), so a stage killed mid-run is
never taken as done. FE stages also keep
solver checkpoints in ``<out>/checkpoints/<key>/`` (:class:`footfe.analysis.Checkpoint`),
so a killed FE stage resumes after its last converged load step.

Example
-------
>>> import tempfile
>>> from footfe.studies.pipeline import Registry, run_pipeline
>>> reg = Registry()
>>> @reg.register("double", "Twice the input", tables=("mesh",))
... def double(ctx):
...     ctx.text(f"element size {ctx.config['mesh']['element_size']} mm")
...     return {"twice": 2 * ctx.config["mesh"]["element_size"]}
>>> cfg = {"mesh": {"element_size": 5.0}}
>>> out = tempfile.mkdtemp()
>>> r1 = run_pipeline(cfg, out, registry=reg)
>>> r2 = run_pipeline(cfg, out, registry=reg)
>>> r1.outputs["double"], r1.records["double"]["cached"], r2.records["double"]["cached"]
({'twice': 10.0}, False, True)
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Registry", "STAGES", "Stage", "StageContext", "PipelineResult", "file_hash", "register_stage",
           "run_pipeline"]


@dataclass
class Stage:
    """One registered stage (see the module docstring).

    key : folder name and registry key; title : the report section's heading;
    fn : ``fn(ctx) -> dict`` or None; tables : study-file tables it reads;
    needs : keys of the stages whose outputs it reads; available : False for an
    analysis footfe does not have yet; version : bump to invalidate old caches;
    enabled : ``enabled(config) -> bool`` (default: the table's ``enabled`` key, or True);
    inputs : ``inputs(config) -> dict`` of the study-file values the stage reads, its cache
    key instead of its whole ``tables`` (for a stage that reads a few keys of another
    stage's table, so that editing the others does not recompute it).
    """

    key: str
    title: str
    fn: object = None
    tables: tuple = ()
    needs: tuple = ()
    available: bool = True
    version: int = 1
    enabled: object = None
    note: str = ""
    inputs: object = None

    def is_enabled(self, config: dict) -> bool:
        """Whether this study runs the stage."""
        if self.enabled is not None:
            return bool(self.enabled(config))
        t = config.get(self.tables[0], {}) if self.tables else {}
        return bool(t.get("enabled", True))


class Registry:
    """Ordered stages; :meth:`register` is a decorator (or a call with ``fn=None`` for a
    stage that is not available yet)."""

    def __init__(self):
        self.stages: dict[str, Stage] = {}

    def register(self, key: str, title: str, *, tables=(), needs=(), available: bool = True, version: int = 1,
                 enabled=None, note: str = "", before: str | None = None, inputs=None):
        """Register ``fn`` under ``key`` (replacing a stage of that key in place, e.g. a
        "not available" placeholder, keeps its place in the order); ``before`` puts a new
        key before an existing one."""

        def deco(fn):
            st = Stage(key, title, fn, tuple(tables), tuple(needs), available, version, enabled, note, inputs)
            if key in self.stages or before is None:
                self.stages[key] = st
            else:
                items = list(self.stages.items())
                i = [k for k, _ in items].index(before)
                self.stages = dict(items[:i] + [(key, st)] + items[i:])
            return fn

        return deco

    def __iter__(self):
        return iter(self.stages.values())

    def __getitem__(self, key: str) -> Stage:
        return self.stages[key]


#: The built-in stages (filled by :mod:`footfe.studies.stages`).
STAGES = Registry()


def register_stage(key: str, title: str, **kwargs):
    """Register a stage on :data:`STAGES` (see :meth:`Registry.register`)."""
    return STAGES.register(key, title, **kwargs)


def file_hash(path, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file (hex, first 16 characters); a folder hashes its files' names and contents."""
    p = Path(path)
    h = hashlib.sha256()
    files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
    for q in files:
        h.update(str(q.relative_to(p) if p.is_dir() else "").encode())
        with open(q, "rb") as fh:
            while b := fh.read(chunk):
                h.update(b)
    return h.hexdigest()[:16]


def _json_default(o):
    if isinstance(o, Path):
        return str(o)
    if hasattr(o, "tolist"):
        return o.tolist()
    if hasattr(o, "item"):
        return o.item()
    return str(o)


def _atomic_json(path: Path, data) -> None:
    text = json.dumps(data, indent=1, default=_json_default)
    if path.is_file() and path.read_text() == text:  # unchanged files keep their time stamp
        return
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    os.replace(tmp, path)


class StageContext:
    """What a stage function gets: ``config`` (the checked study file), ``folder`` (its
    output folder), ``out`` (the study's output folder), ``inputs`` (outputs of the
    stages it needs), ``checkpoint_dir`` (for :class:`footfe.analysis.Checkpoint`),
    the executor of independent solves (:meth:`executor_options`), ``progress`` (the
    reporter, see :mod:`footfe.studies.progress`) and the section it
    builds (``blocks``)."""

    def __init__(self, stage: Stage, config: dict, out: Path, inputs: dict, progress):
        self.stage = stage
        self.config = config
        self.out = out
        self.folder = out / "stages" / stage.key
        self.checkpoint_dir = out / "checkpoints" / stage.key
        self.inputs = inputs
        self.progress = progress
        self.blocks: list[dict] = []
        self.provenance: dict = {}

    def path(self, name: str) -> Path:
        """A file of this stage's folder."""
        return self.folder / name

    def rel(self, path) -> str:
        """``path`` relative to the study's output folder (for the report)."""
        return str(Path(path).resolve().relative_to(self.out.resolve()))

    def text(self, text: str, kind: str = "text") -> None:
        """A paragraph of the section (``kind`` "note" for a highlighted remark)."""
        self.blocks.append({"kind": kind, "text": str(text)})

    def figure(self, path, caption: str) -> None:
        """A PNG figure (written by the stage) with its caption."""
        self.blocks.append({"kind": "figure", "path": self.rel(path), "caption": caption})

    def table(self, name: str, header, rows, caption: str) -> Path:
        """Write ``rows`` as ``<name>.csv`` in the stage folder and add it to the section."""
        import csv

        p = self.path(f"{name}.csv")
        with open(p, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(header))
            for r in rows:
                w.writerow([f"{v:.6g}" if isinstance(v, float) else ("" if v is None else v) for v in r])
        self.blocks.append({"kind": "table", "path": self.rel(p), "caption": caption})
        return p

    def executor_options(self) -> dict:
        """``kind``, ``workers``, ``scheduler`` of the study file's ``[study]`` table (serial
        when it has none), for :func:`footfe.analysis.executor.make_executor`. Not part of a
        stage's cache hash: every executor gives the same results."""
        st = self.config.get("study", {})
        return {"kind": st.get("executor") or "serial", "workers": st.get("workers"), "scheduler": st.get("scheduler")}

    def log(self, message: str) -> None:
        """A line in the progress display and the log file."""
        if self.progress is not None:
            self.progress.message(f"{self.stage.key}: {message}")


@dataclass
class PipelineResult:
    """``outputs`` per stage key, ``records`` (per stage: status, cached, wall_s, hash,
    section file), ``wall_s`` of the whole run."""

    outputs: dict = field(default_factory=dict)
    records: dict = field(default_factory=dict)
    wall_s: float = 0.0


def _input_hash(stage: Stage, config: dict, upstream: dict) -> str:
    h = hashlib.sha256()
    if stage.inputs is not None:
        tables = stage.inputs(config)
    else:
        tables = {t: config.get(t, {}) for t in stage.tables}
    h.update(json.dumps({"key": stage.key, "version": stage.version, "tables": tables}, sort_keys=True,
                        default=_json_default).encode())
    for t in tables.values():
        for v in (t.values() if isinstance(t, dict) else [t]):
            for p in (v if isinstance(v, list) else [v]):
                if isinstance(p, Path) and p.exists():
                    h.update(file_hash(p).encode())
    for k in stage.needs:
        h.update(f"{k}:{upstream.get(k, '')}".encode())
    return h.hexdigest()[:16]


def _section(stage: Stage, status: str, blocks: list, extra: dict | None = None) -> dict:
    return {"key": stage.key, "title": stage.title, "status": status, "blocks": blocks, **(extra or {})}


def run_pipeline(config: dict, out, *, registry: Registry | None = None, progress=None) -> PipelineResult:
    """Run every stage of ``registry`` (default :data:`STAGES`) on the checked study
    ``config`` into ``out``; cached stages are read back (see the module docstring).

    Each stage leaves ``stages/<key>/section.json`` (its report section: ``title``,
    ``status`` "done" / "cached" / "not available" / "disabled", ``blocks``) and, once
    complete, ``done.json``. An error in a stage is re-raised after its section is
    written with status "failed" (no ``done.json``)."""
    reg = registry or STAGES
    out = Path(out)
    (out / "stages").mkdir(parents=True, exist_ok=True)
    res = PipelineResult()
    hashes: dict[str, str] = {}
    t_all = time.perf_counter()
    stages = list(reg)
    for i, st in enumerate(stages):
        folder = out / "stages" / st.key
        if progress is not None:
            progress.stage(st.key, st.title, i, len(stages))
        if not st.available or st.fn is None or not st.is_enabled(config):
            status = "disabled" if st.available and st.fn is not None else "not available"
            folder.mkdir(parents=True, exist_ok=True)
            text = (st.note or f"{st.title}: not available in this version of footfe (the analysis has not landed).")
            if status == "disabled":
                text = f"{st.title}: switched off in the study file."
            _atomic_json(folder / "section.json", _section(st, status, [{"kind": "note", "text": text}]))
            res.records[st.key] = {"status": status, "cached": False, "wall_s": 0.0}
            if progress is not None:
                progress.stage_done(st.key, status, 0.0)
            continue
        missing = [k for k in st.needs if k not in res.outputs]
        if missing:
            raise ValueError(f"stage {st.key} needs {', '.join(missing)}, which did not run (switched off?)")
        h = _input_hash(st, config, hashes)
        done = folder / "done.json"
        t0 = time.perf_counter()
        if done.is_file():
            try:
                marker = json.loads(done.read_text())
            except ValueError:
                marker = {}
            if marker.get("hash") == h:
                res.outputs[st.key] = marker.get("outputs", {})
                hashes[st.key] = h
                res.records[st.key] = {"status": "cached", "cached": True, "wall_s": marker.get("wall_s", 0.0),
                                       "hash": h, "provenance": marker.get("provenance", {})}
                if progress is not None:
                    progress.stage_done(st.key, "cached", marker.get("wall_s", 0.0))
                continue
        attempt = folder / "attempt.json"
        try:
            same = json.loads(attempt.read_text()).get("hash") == h
        except (OSError, ValueError):
            same = False
        if not same:  # other inputs: nothing of the old attempt is valid, its checkpoints neither
            # (a checkpoint of an unchanged model would resume steps whose VTU files went
            # with the folder)
            for old in (folder, out / "checkpoints" / st.key):
                if old.exists():
                    shutil.rmtree(old)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "section.json").unlink(missing_ok=True)
        done.unlink(missing_ok=True)
        _atomic_json(attempt, {"hash": h})
        if same and progress is not None:
            progress.message(f"{st.key}: continuing an interrupted run of the same inputs")
        ctx = StageContext(st, config, out, {k: res.outputs[k] for k in st.needs}, progress)
        try:
            outputs = st.fn(ctx) or {}
        except BaseException as exc:
            _atomic_json(folder / "section.json", _section(st, "failed", ctx.blocks + [
                {"kind": "note", "text": f"{st.title} failed: {exc}"}]))
            raise
        wall = time.perf_counter() - t0
        _atomic_json(folder / "section.json", _section(st, "done", ctx.blocks))
        _atomic_json(done, {"hash": h, "outputs": outputs, "wall_s": wall, "provenance": ctx.provenance})
        res.outputs[st.key] = outputs
        hashes[st.key] = h
        res.records[st.key] = {"status": "done", "cached": False, "wall_s": wall, "hash": h,
                               "provenance": ctx.provenance}
        if progress is not None:
            progress.stage_done(st.key, "done", wall)
    res.wall_s = time.perf_counter() - t_all
    return res
