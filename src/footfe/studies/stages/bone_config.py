"""The bone configuration stage: the joint angles at the instant of peak MTH pressure
(Table 4.2, Fig. 4.4; :mod:`footfe.studies.bone_config`).

Opt-in (``[bone_configuration] enabled = true``): the search costs tens of solves. On the
subject's mesh and the ``[gait_instant]`` GRF it fits the angles of ``joints`` to a
measured ``pressure`` frame (any format ``footfe gait`` reads: the frame of peak MTH
pressure), or, without one, runs the twin case: the measured peaks are the model's own at
``twin_angles``. Units mm, N, kPa, deg.
"""

from __future__ import annotations

import numpy as np

from .subject import load_mesh

__all__ = ["bone_config_stage"]


def bone_config_stage(ctx) -> dict:
    """Run the search; Table 4.2 and the angles / moments as CSV, the three maps."""
    from ...gait.pressure_io import read_pressure_file
    from ..bone_config import MASKS, fit_bone_config, make_setup, measured_peaks, scale_to_phantom, solve_angles

    cfg = ctx.config["bone_configuration"]
    mesh = load_mesh(ctx.out, ctx.inputs["subject"])
    joints = tuple(j.strip() for j in cfg["joints"].split(",") if j.strip()) or None
    setup = make_setup(mesh, joints, tuple(ctx.config["gait_instant"]["grf"]))
    rec = None
    if cfg["pressure"] is None:
        if len(cfg["twin_angles"]) != len(setup.joints):
            raise ValueError(f"bone configuration twin: {len(cfg['twin_angles'])} twin angles for the joints "
                             f"{', '.join(setup.joints)}")
        truth = np.radians(np.asarray(cfg["twin_angles"], dtype=float))
        t = solve_angles((setup, truth, None, False))
        if not t.ok:
            raise ValueError(f"bone configuration twin: the model does not solve at the twin angles ({t.reason})")
        measured, source = t.peaks_kpa, "the twin (the model's own peaks at the twin angles)"
    else:
        rec = read_pressure_file(cfg["pressure"], side=ctx.config["gait"]["side"])
        measured, frame = measured_peaks(rec)
        rec, _ = scale_to_phantom(rec, mesh)
        source = f"frame {frame} of {rec.source}"
    ctx.log(f"bone configuration search over {', '.join(setup.joints)}")
    res = fit_bone_config(setup, measured, max_iterations=int(cfg["max_iterations"]), log=ctx.log)
    if rec is not None:
        res.show_measured(rec, frame)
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
    ctx.figure(res.plot(ctx.path("maps.png")), "Measured, initial and optimised plantar pressure maps (Fig. 4.4).")
    ctx.text(f"{res.solves} solves, {res.newton_iterations} Newton iterations, {res.wall_s:.0f} s; {res.message}")
    (ctx.folder / "bone_config.json").write_text(res.to_json())
    return {"joints": list(res.joints), "angles_deg": res.angles_deg.tolist(), "rms_kPa": r}
