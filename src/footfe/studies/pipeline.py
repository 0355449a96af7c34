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

__all__ = ["Registry", "STAGES", "Stage", "StageContext", "PipelineResult", "cpu_seconds", "file_hash",
           "planned_solves",
           "register_stage", "run_pipeline"]


@dataclass
class Stage:
    """One registered stage (see the module docstring).

    key : folder name and registry key; title : the report section's heading;
    fn : ``fn(ctx) -> dict`` or None; tables : study-file tables it reads;
    needs : keys of the stages whose outputs it reads; available : False for an
    analysis footfe does not have yet; version : bump to invalidate old caches;
    enabled : ``enabled(config) -> bool`` (default: the table's ``enabled`` key, or True);
    uses : keys of earlier stages whose outputs it reads when they ran (their hash, or
    their status when they did not, is part of its own: switching one on or editing it
    recomputes this stage); optional : an error of this stage does not end the study (its
    section says "failed" and why, the stages after it run, the command exits non-zero);
    plan : ``plan(config) -> int | None``, the solves the stage makes (an upper bound
    where it stops early; None: unknown), for the time-left estimate.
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
    uses: tuple = ()
    optional: bool = False
    plan: object = None
    inputs: object = None

    def planned_solves(self, config: dict) -> int | None:
        """The solves this stage plans for ``config`` (None: unknown)."""
        return None if self.plan is None else self.plan(config)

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
                 enabled=None, note: str = "", before: str | None = None, uses=(), optional: bool = False,
                 plan=None, inputs=None):
        """Register ``fn`` under ``key`` (replacing a stage of that key in place, e.g. a
        "not available" placeholder, keeps its place in the order); ``before`` puts a new
        key before an existing one."""

        def deco(fn):
            st = Stage(key, title, fn, tuple(tables), tuple(needs), available, version, enabled, note, tuple(uses),
                       bool(optional), plan, inputs)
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
    section file; ``error`` of a failed optional stage), ``wall_s`` of the whole run."""

    outputs: dict = field(default_factory=dict)
    records: dict = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def failed(self) -> dict:
        """``{key: reason}`` of the (optional) stages that failed; empty when all went through."""
        return {k: r.get("error", "") for k, r in self.records.items() if r.get("status") == "failed"}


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
    for k in stage.uses:
        h.update(f"uses {k}:{upstream.get(k, 'did not run')}".encode())
    return h.hexdigest()[:16]


def _section(stage: Stage, status: str, blocks: list, extra: dict | None = None) -> dict:
    return {"key": stage.key, "title": stage.title, "status": status, "blocks": blocks, **(extra or {})}


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and its finished children, s: on a shared
    machine the measure of a stage's work that the other users' load does not inflate."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _reason(exc: Exception) -> str:
    """An error in the user's words: the message, with the exception's name only where the
    message alone would not say what went wrong."""
    text = str(exc).strip()
    return text if text and isinstance(exc, (ValueError, OSError, ArithmeticError)) else \
        f"{type(exc).__name__}: {text}".rstrip(": ")


def _fail(stage: Stage, folder: Path, reason: str, res: "PipelineResult", progress, blocks: list) -> None:
    """Record an optional stage that failed: its section says so and why (no ``done.json``,
    so the next run tries it again)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "done.json").unlink(missing_ok=True)
    _atomic_json(folder / "section.json", _section(stage, "failed", blocks + [
        {"kind": "note", "text": f"{stage.title} failed: {reason}. The other sections are complete; this one "
                                 "is not (see study.log)."}]))
    res.records[stage.key] = {"status": "failed", "cached": False, "wall_s": 0.0, "error": reason}
    if progress is not None:
        progress.stage_done(stage.key, "failed", 0.0)


def _cached_hash(folder: Path) -> str | None:
    try:
        return json.loads((folder / "done.json").read_text()).get("hash")
    except (OSError, ValueError):
        return None


def planned_solves(stages, config: dict, out) -> dict:
    """``{key: solves}`` each stage will make in a run of ``config`` into ``out``: 0 for a
    stage that is off or whose cache is valid, else its ``plan`` (None: unknown). The
    hashes are those the run computes (switched-off stages count as such)."""
    out = Path(out)
    hashes: dict = {}
    plan: dict = {}
    for st in stages:
        if not st.available or st.fn is None or not st.is_enabled(config):
            hashes[st.key] = "disabled" if st.available and st.fn is not None else "not available"
            plan[st.key] = 0
            continue
        h = _input_hash(st, config, hashes)
        hashes[st.key] = h
        plan[st.key] = 0 if _cached_hash(out / "stages" / st.key) == h else st.planned_solves(config)
    return plan


def run_pipeline(config: dict, out, *, registry: Registry | None = None, progress=None) -> PipelineResult:
    """Run every stage of ``registry`` (default :data:`STAGES`) on the checked study
    ``config`` into ``out``; cached stages are read back (see the module docstring).

    Each stage leaves ``stages/<key>/section.json`` (its report section: ``title``,
    ``status`` "done" / "cached" / "not available" / "disabled", ``blocks``) and, once
    complete, ``done.json``. An error in a stage is re-raised after its section is
    written with status "failed" (no ``done.json``); an error in an ``optional`` stage is
    recorded instead (:attr:`PipelineResult.failed`) and the stages after it run (those
    that need it are failed too, those that ``use`` it run without it)."""
    reg = registry or STAGES
    out = Path(out)
    (out / "stages").mkdir(parents=True, exist_ok=True)
    res = PipelineResult()
    hashes: dict[str, str] = {}
    t_all = time.perf_counter()
    stages = list(reg)
    if progress is not None and hasattr(progress, "plan"):
        progress.plan(planned_solves(stages, config, out))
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
        failed = [k for k in missing if res.records.get(k, {}).get("status") == "failed"]
        if failed and st.optional:
            _fail(st, folder, f"it needs the {', '.join(failed)} stage, which failed", res, progress, [])
            continue
        if missing:
            raise ValueError(f"stage {st.key} needs {', '.join(missing)}, which did not run (switched off?)")
        for k in st.uses:  # a used stage that failed (or was off) enters the hash as such
            if k not in hashes and k in res.records:
                hashes.setdefault(k, res.records[k]["status"])
        h = _input_hash(st, config, hashes)
        done = folder / "done.json"
        t0 = time.perf_counter()
        c0 = cpu_seconds()
        if done.is_file():
            try:
                marker = json.loads(done.read_text())
            except ValueError:
                marker = {}
            marker = marker if isinstance(marker, dict) else {}
            if marker.get("hash") == h:
                res.outputs[st.key] = marker.get("outputs", {})
                hashes[st.key] = h
                res.records[st.key] = {"status": "cached", "cached": True, "wall_s": marker.get("wall_s", 0.0),
                                       "cpu_s": marker.get("cpu_s"), "hash": h,
                                       "provenance": marker.get("provenance", {})}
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
        inputs = {k: res.outputs[k] for k in st.needs + st.uses if k in res.outputs}
        ctx = StageContext(st, config, out, inputs, progress)
        if progress is not None and hasattr(progress, "plan_stage"):
            progress.plan_stage(st.key, st.planned_solves(config))
        try:
            outputs = st.fn(ctx) or {}
        except Exception as exc:
            if not st.optional:
                _atomic_json(folder / "section.json", _section(st, "failed", ctx.blocks + [
                    {"kind": "note", "text": f"{st.title} failed: {exc}"}]))
                raise
            import traceback

            if progress is not None and hasattr(progress, "log_only"):
                progress.log_only(traceback.format_exc())
            _fail(st, folder, _reason(exc), res, progress, ctx.blocks)
            continue
        except BaseException as exc:
            _atomic_json(folder / "section.json", _section(st, "failed", ctx.blocks + [
                {"kind": "note", "text": f"{st.title} failed: {exc}"}]))
            raise
        wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
        _atomic_json(folder / "section.json", _section(st, "done", ctx.blocks))
        _atomic_json(done, {"hash": h, "outputs": outputs, "wall_s": wall, "cpu_s": cpu, "provenance": ctx.provenance})
        res.outputs[st.key] = outputs
        hashes[st.key] = h
        res.records[st.key] = {"status": "done", "cached": False, "wall_s": wall, "cpu_s": cpu, "hash": h,
                               "provenance": ctx.provenance}
        if progress is not None:
            progress.message(f"{st.key}: CPU {cpu:.1f} s (this process and its children)")
        if progress is not None:
            progress.stage_done(st.key, "done", wall)
    res.wall_s = time.perf_counter() - t_all
    return res
