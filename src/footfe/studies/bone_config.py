"""Bone configuration at the instant of peak MTH pressure: the search of the study's Table 4.2
(mm, N, MPa, rad; pressures in the tables in kPa, angles in deg).

The mesh comes from a relaxed foot; at push-off the bones sit differently. With the
midfoot load held constant, :func:`fit_bone_config` adjusts the dorsi/plantarflexion
angles of the metatarsals at the TMT joints and of the phalanx groups at the MTP joints
(those of :func:`footfe.model.joints.study_joints` present in the mesh, or a chosen
subset) until the model's peak plantar pressure in the 10 masks (MTH1-5, hallux,
toe2-5) matches the measured peaks:

* the model's contact pressure is integrated over a fixed mat sensor grid
  (:func:`footfe.analysis.pressure_map`, emed 4 sensors/cm^2 by default) that covers the
  plantar surface's plan view, so every solve is read on the same sensors;
* the masks are built once on that grid from the mesh landmarks
  (:func:`footfe.analysis.map_masks.forefoot_masks` on the plantar footprint), so a
  probe's residual never jumps because a mask moved;
* during the search the floor is frictionless and the GRF vertical only (as the study);
  a final solve with the optimised angles then uses friction 0.5 and the full GRF;
* the search is a trust-region Gauss-Newton least-squares (``scipy.optimize.least_squares``,
  ``trf`` with angle bounds) on the residuals ``model - measured`` (kPa); the Jacobian is
  formed by forward-difference probes of :data:`STEP_DEG`, one solve per angle (or, opt-in,
  updated by Broyden's rank-one formula between such sweeps: :data:`JACOBIANS`), mapped over a
  :mod:`footfe.analysis.executor` (serial, processes or dask: identical results, to the
  bit), each probe (and each trial step within :data:`WARM_TRIAL_DEG` of the last base)
  continued from the state of the last converged base solve (its joint angles ramped from
  the base's, never a ramp from rest) and solved single-threaded (:data:`SEARCH_OPTIONS`), so its outcome depends on its
  inputs only, not on the worker that ran it or on what that worker ran before;
* a search that converges with its RMS residual above the noise (a local minimum, or a
  misfit) is run again from either side of its optimum along the direction the peaks see
  least (:data:`RESTARTS`), and the lowest optimum is kept.

The joint moments that hold the optimised angles are the joint chain's reactions of the
final solve (``joint_moment_Nmm`` of the step summary).

Measured peaks of a recorded frame come from :func:`measured_peaks` (masks of
:func:`footfe.gait.masks.foot_masks` on the whole footprint); :func:`scale_to_phantom`
rescales a recording's sensor pitch so that its MTH2-to-toe-tip length equals the
model's (a forefoot model has no heel; the per-mask peaks do not change, lengths and
areas do).

Example
-------
>>> import numpy as np
>>> rms_kpa(np.array([3.0, 4.0]), np.array([0.0, 0.0]))
3.5355...
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..model.spec import STUDY_GRF_N, Floor
from .bone_config_ident import PRESSURE_STEP_KPA, angle_identifiability
from .bone_config_result import MASKS, BoneConfigResult, rms_kpa

__all__ = ["MASKS", "JACOBIANS", "RESTARTS", "RESTART_MAX_DEG", "SEARCH_OPTIONS", "STEP_DEG", "WARM_TRIAL_DEG",
           "BoneConfigSetup", "BoneConfigResult", "ProbeOutcome", "fit_bone_config",
           "broyden_update", "make_setup", "read_angles",
           "measured_peaks", "rms_kpa", "scale_to_phantom", "solve_angles"]


#: Friction coefficient of the final solve (the study's).
FINAL_FRICTION = 0.5

#: Solver options of the search: with the Job's default force tolerance (1e-6) the
#: frictionless, free-midfoot solve leaves ~0.005 mm of play in its soft modes, so two runs
#: at the same angles differ by a few kPa; 1e-9 brings a warm-started solve within 0.02 mm
#: of a cold one. One BLAS / PARDISO thread: a threaded factorisation adds in a run-dependent
#: order, and the soft modes amplify that last-bit noise to 1e-5..1e-4 mm between two solves
#: of the same task; single-threaded, a task gives the same bits in any process, so the
#: search is identical serially and on any executor.
SEARCH_OPTIONS = {"rtol_force": 1e-9, "threads": 1}

#: Forward-difference step of the probes, deg. A probe continues from the base solve's
#: state (:class:`~footfe.analysis.WarmStart`). At :data:`SEARCH_OPTIONS` a warm and a cold
#: probe agree to 1e-8 kPa, so 0.01 deg is far above the objective's noise; a longer step
#: sees the contact's curvature: on the 4k phantom 0.1 deg misread the weakest direction of
#: the peaks' Jacobian 3x too flat, and the search crept along it (docs/bone_config.md).
STEP_DEG = 0.01

#: A trial step (a new base) continues from the last base only if no angle moves by more
#: than this, deg; a longer one is solved cold. Phantom at 26k (docs/bone_config.md): a
#: cold base takes 20 Newton iterations (the floor's travel probes), a continuation 5 for
#: 0.1 deg, 25 for +1 deg on every joint and 48 for a step of 1-3 deg per joint. The
#: crossover lies between 0.1 and 1 deg and was not measured closer: 0.5 is a guess.
WARM_TRIAL_DEG = 0.5


#: Restarts of a search that converged above the noise (:func:`fit_bone_config`): one from
#: either side of its optimum along the least-seen direction of the peaks. The mask peaks
#: are maxima over sensors, so a peak that switches sensors puts a kink, and with it a local
#: minimum, in the objective; along a direction the peaks see strongly the search does not
#: stop there, along the weakest it may (6 mm twin TMT1 +2, MTP1 -3, TMT2 -1 deg: a local
#: minimum at MTP1 -8.5 deg, RMS 4.1 kPa, where the hallux peak changes sensor;
#: docs/bone_config.md).
RESTARTS = 2

#: A restart starts at most this far from the optimum, deg: the linearised residual's reach
#: ``|r| / s_min`` along the weakest singular direction, capped here (a real frame's misfit
#: would otherwise send it to the bounds).
RESTART_MAX_DEG = 5.0


@dataclass(frozen=True)
class BoneConfigSetup:
    """Everything a probe solve needs (picklable: sent to the executor's workers).

    Attributes
    ----------
    mesh : FootMesh
    joints : tuple of str, the searched joints (``TMT1``, ``MTP1``, ...)
    grf : (3,) N, the full GRF (medio-lateral, antero-posterior, vertical)
    layout : SensorLayout, the fixed mat grid (plan view x, y)
    masks : dict mask -> (k,) bool over the layout's sensors
    materials : dict tissue -> Material (None: the study's presets)
    increments : 1 / size of the first increment of a cold solve
    options : solver options for the :class:`~footfe.analysis.Job` (default
        :data:`SEARCH_OPTIONS`)
    """

    mesh: object
    joints: tuple
    grf: tuple
    layout: object
    masks: dict
    materials: dict | None = None
    increments: int = 5
    options: dict = field(default_factory=lambda: dict(SEARCH_OPTIONS))


@dataclass
class ProbeOutcome:
    """One solve: ``peaks_kpa`` per mask (:data:`MASKS` order), ``u`` the displacements (for
    the next warm start), the map image (MPa), joint moments (N mm), Newton iterations,
    wall time, CPU time of the process that ran it (s) and sparse factorizations;
    ``cold_fallback`` True when a warm start could not be continued and the solve started
    from rest; ``ok`` False with ``reason`` when the solve failed."""

    ok: bool
    peaks_kpa: np.ndarray | None = None
    u: np.ndarray | None = None
    image: np.ndarray | None = None
    moments_Nmm: dict = field(default_factory=dict)
    newton: int = 0
    wall_s: float = 0.0
    reason: str = ""
    cpu_s: float = 0.0
    factorizations: int = 0
    cold_fallback: bool = False


def _model(setup: BoneConfigSetup, angles, final: bool):
    from .scenarios import gait_instant_model

    grf = tuple(setup.grf) if final else (0.0, 0.0, float(setup.grf[2]))
    floor = Floor(friction=FINAL_FRICTION if final else 0.0)
    return gait_instant_model(setup.mesh, grf_N=grf, joint_angles=dict(zip(setup.joints, map(float, angles))),
                              floor=floor, materials=setup.materials, increments=setup.increments)


def solve_angles(task) -> ProbeOutcome:
    """Solve the gait instant at joint angles ``angles`` (rad) and read the mask peaks.

    ``task`` is ``(setup, angles, warm_u, final)``: ``warm_u`` (npoints, 3) or None,
    ``final`` selects friction 0.5 and the full GRF instead of the search conditions.
    Module-level and picklable, for :meth:`footfe.analysis.executor.Executor.map`;
    a failed solve returns ``ok=False`` (the search then steps the other way).
    """
    from ..analysis import FieldCollector, Job, WarmStart, compile
    from ..analysis.pressure_map import pressure_map
    from ..solve import SolveFailed

    setup, angles, warm_u, final = task
    t0, c0 = time.perf_counter(), time.process_time()
    problem = compile(_model(setup, angles, final))
    plugins = [FieldCollector()] + ([WarmStart([warm_u])] if warm_u is not None else [])
    try:
        res = Job(problem, plugins, options=setup.options).run()
    except (SolveFailed, ValueError) as exc:
        return ProbeOutcome(False, wall_s=time.perf_counter() - t0, reason=str(exc), cpu_s=time.process_time() - c0)
    finally:
        # PARDISO keeps a factorization in MKL's memory until it is freed: a dropped problem
        # would leak it (at 26k a search grew to 12 GB in ~20 solves; docs/bone_config.md)
        for linear in problem.linear_solvers.values():
            linear.release()
    rec = res.steps[0]
    name = next(iter(rec.contacts))
    cf = rec.contacts[name]
    p = np.zeros(len(problem.mesh.points))
    p[cf.nodes] = cf.pressure
    pmap = pressure_map(problem.mesh.points + rec.u, problem.facets[name], p, setup.layout)
    peaks = pmap.region_peaks(setup.masks)
    return ProbeOutcome(True, 1000.0 * np.array([peaks[m] for m in MASKS]), rec.u, pmap.image(),
                        dict(rec.summary.get("joint_moment_Nmm", {})), int(rec.summary["newton_iterations"]),
                        time.perf_counter() - t0, cpu_s=time.process_time() - c0,
                        factorizations=int(res.solver["timings"].get("n_factorize", 0)),
                        cold_fallback=bool(res.solver["timings"].get("warm_start_failed", 0)))


def make_setup(mesh, joints=None, grf_N=STUDY_GRF_N, pitch: float = 5.0, materials=None, increments: int = 5,
               options: dict | None = None) -> BoneConfigSetup:
    """A :class:`BoneConfigSetup` on ``mesh``: the joints present (or ``joints``, checked),
    the fixed sensor grid of ``pitch`` mm (default emed) over the plantar surface's plan
    view and the 10 masks on it. Raises ValueError in the user's words."""
    from ..analysis.map_masks import forefoot_masks
    from ..analysis.pressure_map import pressure_map
    from ..analysis.sensors import SensorLayout
    from ..model.joints import JOINT_NAME, study_joints

    present = [j.name for j in study_joints(mesh)]
    if joints is None:
        joints = present
    joints = tuple(joints)
    bad = [j for j in joints if not JOINT_NAME.match(j)]
    if bad:
        raise ValueError(f"unknown joint(s) {', '.join(bad)}; joints are TMT1..TMT5 and MTP1..MTP5")
    missing = [j for j in joints if j not in present]
    if missing:
        raise ValueError(f"the mesh has no bones for joint(s) {', '.join(missing)} (it has {', '.join(present)})")
    if not joints:
        raise ValueError("no joint to adjust")
    if not pitch > 0:
        raise ValueError(f"sensor pitch must be > 0 mm, got {pitch!r}")
    plantar = mesh.surface_sets["plantar"]
    xy = mesh.points[np.unique(plantar)][:, :2]
    layout = SensorLayout.covering(xy, pitch, margin=2)
    # the footprint of the whole plantar surface (unit pressure): masks independent of any solve
    foot = pressure_map(mesh.points, plantar, np.ones(len(mesh.points)), layout, measure="plate")
    masks = forefoot_masks(foot, mesh.landmarks, threshold=0.05).masks
    return BoneConfigSetup(mesh, joints, tuple(float(g) for g in grf_N), layout, {m: masks[m] for m in MASKS},
                           materials, int(increments), dict(SEARCH_OPTIONS if options is None else options))


def measured_peaks(recording, frame: int | None = None) -> tuple[np.ndarray, int]:
    """Peak pressure (kPa) per mask (:data:`MASKS` order) of a measured recording and the
    frame read: ``frame`` or, by default, the frame of the highest MTH pressure (the
    peak-MTH instant). The masks are :func:`footfe.gait.masks.foot_masks` of the
    recording's footprint (raises :class:`~footfe.gait.errors.GaitDataError` when it
    has none)."""
    from ..gait.masks import foot_masks

    masks = foot_masks(recording)
    p = np.asarray(recording.pressure, dtype=float)
    if frame is None:
        frame = int(np.argmax(recording.region_peak(masks.region("MTH"))))
    if not 0 <= frame < p.shape[0]:
        raise ValueError(f"frame must be 0..{p.shape[0] - 1}, got {frame}")
    return np.array([float(p[frame][masks.masks[m]].max()) if masks.masks[m].any() else 0.0 for m in MASKS]), frame


def scale_to_phantom(recording, mesh):
    """``(recording, factor)``: the recording with its sensor positions, pitch and areas
    scaled so that its length from the centroid of its MTH2 mask to its most anterior
    contact sensor equals the model's (``MTH2_centre`` to the most anterior point of the
    ``mesh``, along the second ray ``MT2_base_centre -> PH2_tip``). A forefoot model has
    no heel, so this forefoot length stands in for the foot length; pressures and the
    per-mask peaks do not change, lengths and areas do."""
    from ..gait.masks import foot_masks

    lm = mesh.landmarks
    fm = foot_masks(recording)
    pos = recording.positions
    contact = recording.peak_pressure() > 0.02 * recording.peak_pressure().max()
    u = pos @ fm.axis
    measured = float(u[contact].max() - u[fm.masks["MTH2"]].mean())
    ray = np.subtract(lm["PH2_tip"], lm["MT2_base_centre"])[:2]
    ray = ray / np.linalg.norm(ray)
    model = float(((mesh.points[:, :2] - np.asarray(lm["MTH2_centre"])[:2]) @ ray).max())
    s = model / measured
    pitch = None if recording.pitch is None else tuple(s * np.asarray(recording.pitch, dtype=float))
    return replace(recording, positions=s * pos, areas=None if recording.areas is None else s**2 * recording.areas,
                   pitch=pitch, source=f"{recording.source} (scaled x{s:.3f} to the model)"), s


def read_angles(path) -> dict:
    """The optimised joint angles of a ``bone_config.json`` (:meth:`BoneConfigResult.to_json`,
    ``footfe bone-config --out``) as ``{joint: rad}`` for
    :func:`footfe.studies.gait_instant_model`. Raises ValueError in the user's words for a
    file that is missing, not JSON or not a bone-configuration result.

    >>> import json, tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "bone_config.json")
    >>> _ = open(f, "w").write(json.dumps({"joints": ["TMT2", "MTP1"], "angles_deg": [-1.5, 0.5]}))
    >>> {k: round(v, 5) for k, v in read_angles(f).items()}
    {'TMT2': -0.02618, 'MTP1': 0.00873}
    """
    from pathlib import Path

    from ..model.joints import JOINT_NAME

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such file (give the bone_config.json of footfe bone-config --out)")
    try:
        doc = json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ValueError(f"{p} is not a JSON file (give the bone_config.json of footfe bone-config --out)") from None
    joints = doc.get("joints") if isinstance(doc, dict) else None
    angles = doc.get("angles_deg") if isinstance(doc, dict) else None
    if not isinstance(joints, list) or not isinstance(angles, list) or len(joints) != len(angles) or not joints:
        raise ValueError(f"{p} has no joints and angles_deg of the same length (is it a footfe bone-config result?)")
    bad = [str(j) for j in joints if not isinstance(j, str) or not JOINT_NAME.match(j)]
    if bad:
        raise ValueError(f"{p}: unknown joint(s) {', '.join(bad)}; joints are TMT1..TMT5 and MTP1..MTP5")
    try:
        deg = np.array(angles, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{p}: angles_deg must be numbers") from None
    if not np.all(np.isfinite(deg)) or np.any(np.abs(deg) > 90):
        raise ValueError(f"{p}: angles_deg must be finite and within +/-90 deg")
    return dict(zip(joints, np.radians(deg).tolist()))


def _map_tasks(executor, setup, xs, warm_u, final=False):
    return executor.map(solve_angles, [(setup, np.radians(x), warm_u, final) for x in xs])


#: How the search forms its Jacobians: ``"fd"`` (default) by a finite-difference sweep (one
#: probe per joint) at every accepted step; ``"broyden"`` by finite differences at the
#: start and then by rank-one updates from each accepted step, with a fresh finite-difference
#: sweep whenever an updated Jacobian's trial step fails to lower the cost, and sweeps only
#: once a step gains less than :data:`ENDGAME` of the cost or the search stops, so that it
#: stops on a finite-difference Jacobian as ``"fd"`` does. Broyden is opt-in until it is
#: measured on the FE searches of many joints (docs/bone_config.md).
JACOBIANS = ("fd", "broyden")


#: A step of an updated Jacobian that lowers the cost by less than this fraction ends the
#: updates: from there on every Jacobian is a finite-difference sweep (near the optimum a
#: rank-one model's steps creep, and the trust region's stopping tests need the true slope).
ENDGAME = 0.05


class _StaleJacobian(Exception):
    """A trial step of an updated (not finite-difference) Jacobian did not lower the cost."""


def broyden_update(J, dx, df):
    """Broyden's rank-one update of the Jacobian ``J`` (m, n) by the step ``dx`` (n,) and the
    change ``df`` (m,) of the residuals along it: the least change of ``J`` (Frobenius norm)
    that makes ``J_new @ dx == df``.

    Example
    -------
    >>> J = np.zeros((2, 2))
    >>> broyden_update(J, np.array([1.0, 0.0]), np.array([2.0, 3.0]))
    array([[2., 0.],
           [3., 0.]])
    """
    dx = np.asarray(dx, dtype=float)
    return J + np.outer(np.asarray(df, dtype=float) - J @ dx, dx) / float(dx @ dx)


def fit_bone_config(setup: BoneConfigSetup, measured_kpa, x0_deg=None, *, executor=None, step_deg: float = STEP_DEG,
                    bound_deg: float = 20.0, max_iterations: int = 10, xtol: float = 1e-3, final: bool = True,
                    jacobian: str = "fd", warm_trial_deg: float = WARM_TRIAL_DEG, noise_kpa: float | None = None,
                    restarts: int = RESTARTS, log=None) -> BoneConfigResult:
    """Search the joint angles that match ``measured_kpa`` (10 peaks, :data:`MASKS` order).

    Parameters
    ----------
    setup : BoneConfigSetup (:func:`make_setup`)
    measured_kpa : (10,) measured peak pressure per mask, kPa
    x0_deg : start angles (deg, ``setup.joints`` order; default 0: the mesh's pose)
    executor : :class:`footfe.analysis.executor.Executor` inside its ``with`` block
        (default serial) for the finite-difference probes
    step_deg : forward-difference step, deg (backward where the forward probe fails;
        :data:`STEP_DEG`)
    bound_deg : the angles stay within +/- this
    max_iterations : trial steps at most (each accepted step is followed by a Jacobian:
        a round of probes, one solve per joint, or a rank-one update)
    xtol : stop when a step is smaller than ``xtol`` times the angles' norm (deg)
    final : also solve with friction 0.5 and the full GRF at the optimum (else the
        search result is repeated as ``final``)
    jacobian : one of :data:`JACOBIANS`
    warm_trial_deg : a trial step continues from the last base if no angle moves farther
        (deg), else it is solved cold (:data:`WARM_TRIAL_DEG`; ``inf``: always continue)
    noise_kpa : noise level of a measured peak for the identifiability section (kPa;
        default :func:`~footfe.studies.bone_config_ident.default_noise_kpa`: the sensors'
        resolution or the RMS residual, the larger)
    restarts : searches at most started again when one converges above the noise (the
        RMS residual over ``noise_kpa``, default the sensors' resolution): from either
        side of its optimum along the Jacobian's weakest singular direction, each with
        ``max_iterations`` trial steps of its own; the lowest optimum is kept
        (:data:`RESTARTS`; 0: none). A search ended by its trial budget is not restarted.
    log : ``log(text)`` gets one line per solve batch

    The result's ``identifiability`` reads the finite-difference Jacobian at the optimum
    (the search's last sweep, or one more sweep if the last Jacobian was not swept there).

    Raises ValueError when the start or the final solve fails.
    """
    from scipy.optimize import least_squares

    from ..analysis.executor import make_executor

    say = log or (lambda text: None)
    meas = np.asarray(measured_kpa, dtype=float).reshape(-1)
    if meas.shape != (len(MASKS),) or not np.all(np.isfinite(meas)) or np.any(meas < 0):
        raise ValueError(f"measured peaks must be {len(MASKS)} pressures >= 0 kPa ({', '.join(MASKS)})")
    n = len(setup.joints)
    x0 = np.zeros(n) if x0_deg is None else np.asarray(x0_deg, dtype=float).reshape(-1)
    if x0.shape != (n,):
        raise ValueError(f"start angles: {n} values needed ({', '.join(setup.joints)}), got {x0.size}")
    if not (np.isfinite(step_deg) and 0 < step_deg < bound_deg):
        raise ValueError(f"finite-difference step must be > 0 and < the bound {bound_deg:g} deg, got {step_deg!r}")
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian must be one of {', '.join(JACOBIANS)}, got {jacobian!r}")
    if not warm_trial_deg >= 0:
        raise ValueError(f"warm_trial_deg must be >= 0 deg, got {warm_trial_deg!r}")
    if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 0:
        raise ValueError(f"restarts must be a whole number >= 0, got {restarts!r}")
    if noise_kpa is not None and not (np.isfinite(noise_kpa) and noise_kpa > 0):
        raise ValueError(f"the noise level must be > 0 kPa, got {noise_kpa!r}")
    t0, restarted = time.perf_counter(), 0
    stats = {"solves": 0, "newton": 0, "cpu": 0.0, "factorizations": 0, "sweeps": 0, "updates": 0, "trials": 0}
    cache: dict = {}
    warm = {"u": None, "x": None}  # the last base: its displacements and angles
    # the last Jacobian: its point, residuals there, and whether finite differences formed it
    last = {"J": None, "x": None, "f": None, "fd": True, "sweep_next": True, "endgame": False}
    own = executor is None
    ex = make_executor("serial") if own else executor
    if own:
        ex.__enter__()

    def count(outs):
        stats["solves"] += len(outs)
        stats["newton"] += sum(o.newton for o in outs)
        stats["cpu"] += sum(o.cpu_s for o in outs)
        stats["factorizations"] += sum(o.factorizations for o in outs)

    def key(x):
        return np.round(x, 10).tobytes()

    def base(x):
        if key(x) not in cache:
            near = warm["x"] is not None and np.abs(x - warm["x"]).max() <= warm_trial_deg
            out = _map_tasks(ex, setup, [x], warm["u"] if near else None)[0]
            count([out])
            if not out.ok and near:  # a poor warm start: once more from rest
                out, near = _map_tasks(ex, setup, [x], None)[0], False
                count([out])
            if not out.ok:
                if not cache:
                    raise ValueError(f"the model does not solve at the start angles: {out.reason}")
                return None
            cache[key(x)] = out
            warm.update(u=out.u, x=np.array(x, dtype=float))
            say(f"solve {stats['solves']}: angles {np.round(x, 2).tolist()} deg, RMS "
                f"{rms_kpa(out.peaks_kpa, meas):.1f} kPa ({out.newton} Newton iterations, "
                f"{'continued' if near and not out.cold_fallback else 'cold'}, {out.cpu_s:.1f} s CPU)")
        return cache[key(x)]

    def residual(x):
        out = base(x)
        # an unsolvable trial step reads as a large residual, so the trust region shrinks
        return (out.peaks_kpa - meas) if out is not None else np.full(len(MASKS), 1e4)

    def fun(x):
        if last["x"] is not None and key(x) != key(last["x"]):
            stats["trials"] += 1
        r = residual(x)
        if not last["fd"] and key(x) != key(last["x"]):
            if r @ r >= last["f"] @ last["f"]:
                raise _StaleJacobian  # the rank-one model misled the step: sweep again at the last point
            if r @ r > (1.0 - ENDGAME) * (last["f"] @ last["f"]):
                last["endgame"] = True  # small gains now: finite differences to the end, as "fd" stops
        return r

    def sweep(x):
        b = base(x)
        h = np.where(x + step_deg > bound_deg, -step_deg, step_deg)
        probes = _map_tasks(ex, setup, [x + h[i] * np.eye(n)[i] for i in range(n)], b.u)
        count(probes)
        bad = [i for i, p in enumerate(probes) if not p.ok]
        if bad:
            h[bad] = -h[bad]
            again = _map_tasks(ex, setup, [x + h[i] * np.eye(n)[i] for i in bad], b.u)
            count(again)
            for i, p in zip(bad, again):
                if not p.ok:
                    raise ValueError(f"probe of {setup.joints[i]} fails both ways: {p.reason}")
                probes[i] = p
        stats["sweeps"] += 1
        say(f"{n} probes done ({stats['solves']} solves): Newton iterations "
            f"{', '.join(str(p.newton) for p in probes)}, {sum(p.cpu_s for p in probes):.1f} s CPU")
        return np.column_stack([(p.peaks_kpa - b.peaks_kpa) / h[i] for i, p in enumerate(probes)])

    def jac(x):
        f = residual(x)
        if jacobian == "fd" or last["sweep_next"] or last["endgame"] or last["J"] is None:
            J, fd = sweep(x), True
        else:
            J, fd = broyden_update(last["J"], x - last["x"], f - last["f"]), False
            stats["updates"] += 1
        last.update(J=J, x=np.array(x, dtype=float), f=f, fd=fd, sweep_next=False)
        return J

    def search(x, limit):
        """The trust-region search from ``x`` until it stops or ``limit`` trial steps (in all)
        are spent: ``(x, message, converged)``."""
        while True:
            budget = limit - stats["trials"]
            try:
                sol = least_squares(fun, x, jac=jac, bounds=(-bound_deg, bound_deg), method="trf", x_scale=1.0,
                                    xtol=xtol, ftol=1e-4, gtol=1e-8, max_nfev=max(budget, 0) + 1)
            except _StaleJacobian:
                x = last["x"]
                last["sweep_next"] = True
                if limit - stats["trials"] > 0:
                    continue
                return x, "trial steps used up", False
            x = sol.x
            if last["fd"] or stats["trials"] >= limit:
                return x, str(sol.message), bool(sol.status > 0)
            # stopped on an updated Jacobian: confirm the stop with a finite-difference one
            last["sweep_next"] = True

    def jacobian_at(x):
        swept_here = last["J"] is not None and last["fd"] and key(last["x"]) == key(x)
        return last["J"] if swept_here else sweep(x)

    def cost(x):
        return rms_kpa(cache[key(x)].peaks_kpa, meas)

    floor = PRESSURE_STEP_KPA / np.sqrt(12.0) if noise_kpa is None else float(noise_kpa)
    try:
        start = base(x0)
        x, message, converged = search(x0, int(max_iterations))
        J = jacobian_at(x)
        while converged and restarted < restarts and cost(x) > floor:
            # a converged search above the noise: a local minimum along the direction the peaks
            # see least (a mask's peak switching sensors), or a misfit; search again from either
            # side of it, as far as the linearised residual reaches along it (docs/bone_config.md)
            r = cache[key(x)].peaks_kpa - meas
            _, sv, vt = np.linalg.svd(J, full_matrices=False)
            reach = RESTART_MAX_DEG if sv[-1] <= 0 else min(float(np.linalg.norm(r)) / sv[-1], RESTART_MAX_DEG)
            found = (x, message, converged)
            for side in (1.0, -1.0):
                if restarted >= restarts or cost(found[0]) <= floor:
                    break
                restarted += 1
                x1 = np.clip(x + side * reach * vt[-1], -bound_deg, bound_deg)
                say(f"restart {restarted} of {restarts}: RMS {cost(x):.2g} kPa above the noise ({floor:.2g} kPa); "
                    f"from {np.round(x1, 2).tolist()} deg, {reach:.2g} deg along the least-seen direction")
                last.update(J=None, x=None, f=None, fd=True, sweep_next=True, endgame=False)
                if base(x1) is None:
                    continue
                y, msg, conv = search(x1, stats["trials"] + int(max_iterations))
                if cost(y) < cost(found[0]):
                    found = (y, msg, conv)
            if key(found[0]) == key(x):
                break  # neither side found a lower minimum
            x, message, converged = found
            J = jacobian_at(x)
        if restarted:
            message += f" (after {restarted} restart{'s' * (restarted != 1)})"
        best = base(x)
        ident = angle_identifiability(J, best.peaks_kpa - meas, x, setup.joints, noise_kpa)
        fin = best
        if final:
            fin = _map_tasks(ex, setup, [x], best.u, True)[0]
            count([fin])
            if not fin.ok:
                fin = _map_tasks(ex, setup, [x], None, True)[0]
                count([fin])
            if not fin.ok:
                raise ValueError(f"the final solve (friction {FINAL_FRICTION:g}, full GRF) failed: {fin.reason}")
    finally:
        if own:
            ex.__exit__(None, None, None)
    lay = setup.layout
    return BoneConfigResult(setup.joints, meas, start.peaks_kpa, best.peaks_kpa, fin.peaks_kpa, x0, np.asarray(x),
                            fin.moments_Nmm, {"initial": start.image, "final": fin.image},
                            tuple(float(v) for v in lay.origin), float(lay.pitch), stats["solves"], stats["newton"],
                            time.perf_counter() - t0, message, cpu_s=stats["cpu"],
                            factorizations=stats["factorizations"], fd_sweeps=stats["sweeps"],
                            broyden_updates=stats["updates"], identifiability=ident, restarts=restarted)
