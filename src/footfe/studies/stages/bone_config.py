"""The bone configuration stage: the joint angles at the instant of peak MTH pressure
(Table 4.2, Fig. 4.4; :mod:`footfe.studies.bone_config`).

Opt-in (``[bone_configuration] enabled = true``): the search costs tens of solves. On the
subject's mesh and the ``[gait_instant]`` GRF it fits the angles of ``joints`` to a
measured ``pressure`` frame (any format ``footfe gait`` reads: the frame of peak MTH
pressure), or, without one, runs the twin case: the measured peaks are the model's own at
``twin_angles``. Units mm, N, kPa, deg.
"""

from __future__ import annotations

import re

import numpy as np

from .subject import load_mesh

__all__ = ["bone_config_stage", "searched_angles"]

#: The search's log lines that count its solves ("solve 3: ...", "2 probes done (5 solves)").
_SOLVES = re.compile(r"^solve (\d+):|\((\d+) solves\)")


def searched_angles(ctx) -> tuple[dict, str]:
    """The joint angles a gait-instant stage solves at: ``{joint: rad}`` of the bone
    configuration search when it ran (an input the stage ``uses``), else ``{}`` (the
    mesh's pose), and a sentence for its section saying which."""
    out = ctx.inputs.get("bone_configuration")
    if out is None:
        why = ("failed (see its section)" if ctx.config["bone_configuration"]["enabled"] else
               "is switched off")
        return {}, (f"Joint angles: the mesh's pose (0 deg at every TMT / MTP joint); the bone configuration "
                    f"search {why}.")
    angles = {j: float(np.radians(a)) for j, a in zip(out["joints"], out["angles_deg"])}
    words = ", ".join(f"{j} {a:+.2f} deg" for j, a in zip(out["joints"], out["angles_deg"]))
    return angles, (f"Joint angles: the bone configuration search's optimised angles (Table 4.2): {words} "
                    f"(positive: dorsiflexion; the other joints at the mesh's pose).")


def bone_config_stage(ctx) -> dict:
    """Run the search; Table 4.2 and the angles / moments as CSV, the three maps."""
    from ...gait.pressure_io import read_pressure_file
    from ..bone_config import MASKS, fit_bone_config, make_setup, measured_peaks, scale_to_phantom, solve_angles

    cfg = ctx.config["bone_configuration"]
    mesh = load_mesh(ctx.out, ctx.inputs["subject"])
    joints = tuple(j.strip() for j in cfg["joints"].split(",") if j.strip()) or None
    setup = make_setup(mesh, joints, tuple(ctx.config["gait_instant"]["grf"]))
    ctx.text(f"Settings of this run: joints {', '.join(setup.joints)}; at most {cfg['max_iterations']} trial steps; "
             f"{mesh.n_cells} cells. The study adjusted all ten TMT / MTP joints on its 40k-element mesh to a "
             f"measured frame: with fewer joints or steps the search below is the method on a reduced problem.",
             "note")

    def log(text):
        ctx.log(text)
        m = _SOLVES.search(text)
        if m and ctx.progress is not None:
            ctx.progress.solved(total=int(m.group(1) or m.group(2)) + twin)
    rec = None
    twin = 1 if cfg["pressure"] is None else 0
    if cfg["pressure"] is None:
        if len(cfg["twin_angles"]) != len(setup.joints):
            raise ValueError(f"bone configuration twin: {len(cfg['twin_angles'])} twin angles for the joints "
                             f"{', '.join(setup.joints)}")
        truth = np.radians(np.asarray(cfg["twin_angles"], dtype=float))
        t = solve_angles((setup, truth, None, False))
        if not t.ok:
            raise ValueError(f"bone configuration twin: the model does not solve at the twin angles ({t.reason})")
        if ctx.progress is not None:
            ctx.progress.solved(1)
        measured, source = t.peaks_kpa, "the twin (the model's own peaks at the twin angles)"
    else:
        rec = read_pressure_file(cfg["pressure"], side=ctx.config["gait"]["side"])
        measured, frame = measured_peaks(rec)
        rec, _ = scale_to_phantom(rec, mesh)
        source = f"frame {frame} of {rec.source}"
    ctx.log(f"bone configuration search over {', '.join(setup.joints)}")
    res = fit_bone_config(setup, measured, max_iterations=int(cfg["max_iterations"]), log=log)
    if rec is not None:
        res.show_measured(rec, frame)
    elif t.image is not None:
        res.show_twin(t.image)
    r = res.rms
    rows = [[m, res.measured[i], res.initial[i], res.optimised[i], res.final[i]] for i, m in enumerate(MASKS)]
    rows.append(["RMS error", None, r["initial"], r["optimised"], r["final"]])
    ctx.table("table_4_2", ["mask", "measured kPa", "initial kPa", "optimised kPa", "final kPa"], rows,
              f"Peak plantar pressure per mask (4 sensors/cm^2 grid), measured: {source}; optimised under the "
              "search conditions (frictionless, vertical GRF), final with friction 0.5 and the full GRF. The study: "
              "RMS 268 -> 87 kPa.")
    ctx.table("angles", ["joint", "initial deg", "optimised deg", "moment N mm"],
              [[j, a0, a, res.moments_Nmm.get(j)] for j, a0, a in zip(res.joints, res.angles_initial_deg,
                                                                       res.angles_deg)],
              "Joint angles (positive: dorsiflexion) and the joint moments that hold them (final solve).")
    idf = res.identifiability
    ctx.table("angle_identifiability", ["joint", "optimised deg", "95 % interval +/- deg", "determined"],
              [[j, a, float(h) if np.isfinite(h) else None, "yes" if d else "no"]
               for j, a, h, d in zip(res.joints, res.angles_deg, idf.half_width_deg, idf.determined)],
              f"Which angles the 10 mask peaks fix: Gauss-Newton intervals from the finite-difference Jacobian at "
              f"the optimum, noise {idf.noise_kpa:.2g} kPa ({idf.noise_source}); determined: within "
              f"+/- {idf.tol_deg:g} deg.")
    ctx.text(idf.verdict())
    ctx.figure(res.plot(ctx.path("maps.png")), "Measured, initial and optimised plantar pressure maps (Fig. 4.4).")
    ctx.text(f"{res.solves} solves, {res.newton_iterations} Newton iterations, {res.wall_s:.0f} s; {res.message}")
    if cfg["pressure"] is None:
        err = ", ".join(f"{j} {a - b:+.2f} deg" for j, a, b in zip(res.joints, res.angles_deg, cfg["twin_angles"]))
        ctx.text(f"Twin check: the search started at 0 deg and ended {err} from the known angles "
                 f"({', '.join(f'{a:g}' for a in cfg['twin_angles'])} deg).")
    ctx.text("The gait instant, the interventions and the gait-instant sensitivity below solve at the optimised "
             "angles.")
    (ctx.folder / "bone_config.json").write_text(res.to_json())
    return {"joints": list(res.joints), "angles_deg": res.angles_deg.tolist(), "rms_kPa": r}
