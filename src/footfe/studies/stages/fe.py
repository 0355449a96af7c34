"""FE stages: the MRI experiment (scenario A) and the barefoot gait instant (internal stress).

Both compile the scenario's :class:`~footfe.model.Model` on the subject's mesh and run it
with :func:`footfe.analysis.run`: VTU per load step and ``summary.json`` /
``results.npz`` in the stage folder, solver checkpoints in ``ctx.checkpoint_dir`` (a
killed run resumes after its last converged step) and the progress plugin. Units mm, N,
MPa (pressures in the tables in kPa where the study gives kPa).
"""

from __future__ import annotations

import numpy as np

from ...analysis.peaks import peak_table, run_peaks
from . import figures
from .mri_images import image_section
from .subject import load_mesh

__all__ = ["gait_instant_stage", "mri_stage"]


def _run(ctx, model):
    from ...analysis import Checkpoint, FieldCollector, Job, SummaryWriter, VTUWriter, compile
    from ..progress import ProgressPlugin

    ctx.log("compiling the model")
    problem = compile(model)
    ctx.log(f"solving {len(model.steps)} load step(s)")
    # the VTU of a step is written before its checkpoint: a step whose checkpoint exists
    # has its VTU file (a kill in between re-solves that step)
    plugins = [FieldCollector(), VTUWriter(ctx.folder, ctx.stage.key), SummaryWriter(ctx.folder),
               Checkpoint(ctx.checkpoint_dir), ProgressPlugin(ctx.progress)]
    res = Job(problem, plugins).run()
    if res.resumed_from:
        ctx.log(f"resumed from the checkpoint after {res.resumed_from} converged load step(s)")
    missing = [s.name for i, s in enumerate(res.steps)
               if not (ctx.folder / f"{ctx.stage.key}_{i + 1}_{s.name}.vtu").is_file()]
    if missing:
        ctx.text(f"No VTU file for the load step(s) {', '.join(missing)} (taken from an older checkpoint).", "note")
    ctx.provenance = {"linear_solver": res.solver.get("linear_solver"), "method": res.solver.get("method"),
                      "options": res.solver.get("options", {}), "wall_s": res.wall_s,
                      "resumed_steps": res.resumed_from, "penalties": res.info.get("penalties", {})}
    return problem, res


def mri_stage(ctx) -> dict:
    """Scenario A per load level: plate force vs travel, peak plantar pressure, contact maps, the
    model over the loaded images and the thickness strain under MTH2 (:mod:`.mri_images`)."""
    from ..scenarios import mri_experiment_model

    cfg = ctx.config["mri_experiment"]
    mesh = load_mesh(ctx.out, ctx.inputs["subject"])
    model = mri_experiment_model(mesh, loads_N=cfg["loads"], increments=cfg["increments"])
    problem, res = _run(ctx, model)
    ip = problem.points["plate"]
    travel = [float(s.u[ip, 2]) for s in res.steps]
    force = [float(s.summary["contacts"]["plate"]["total_force_N"][2]) for s in res.steps]
    fig, ax = figures.new_figure()
    ax.plot([0.0] + travel, [0.0] + force, "o-", label="footfe (one marker per load level)")
    ax.set_xlabel("plate travel (mm, upwards)")
    ax.set_ylabel("plate force (N)")
    ax.legend()
    ctx.figure(figures.save(fig, ctx.path("force_travel.png")), "Plate force vs plate travel over the load levels.")
    rows = []
    for s, t, f in zip(res.steps, travel, force):
        c = s.summary["contacts"]["plate"]
        rows.append([s.name, f, t, 1000.0 * c["peak_pressure_MPa"], 1000.0 * c["sensor_grid_4_per_cm2_peak_MPa"],
                     c["contact_area_mm2"], s.summary.get("newton_iterations")])
    ctx.table("levels", ["level", "plate force N", "plate travel mm", "peak plantar pressure kPa (nodal)",
                         "peak kPa (4 sensors/cm^2 grid)", "contact area mm^2", "Newton iterations"], rows,
              "Per load level: force, travel and peak plantar pressure on the plate.")
    n = len(res.steps)
    fig, axes = figures.new_figure(1, n, size=(4.0, 4.0))
    pts = res.mesh["points"]
    for ax, s in zip(axes[0], res.steps):
        cf = s.contacts["plate"]
        figures.node_map(ax, pts[cf.nodes, :2], 1000.0 * cf.pressure, "contact pressure (kPa)")
        ax.set_title(f"{s.name}: peak {1000.0 * cf.pressure.max():.0f} kPa", fontsize=9)
    ctx.figure(figures.save(fig, ctx.path("contact_pressure.png")),
               "Plantar contact pressure on the plate at each load level (nodes at their reference x, y).")
    last = res.steps[-1]
    _surface_renders(ctx, ctx.folder / f"{ctx.stage.key}_{len(res.steps)}_{last.name}.vtu",
                     [("contact_pressure", f"contact pressure at {last.name} (MPa)", "plasma")])
    plate_z = float(res.mesh["points"][ip, 2])
    thickness = image_section(ctx, mesh, res, [plate_z + t for t in travel])
    return {"levels": [r[0] for r in rows], "peak_pressure_kPa": [r[3] for r in rows], "travel_mm": travel,
            **thickness}


def _surface_renders(ctx, vtu, fields) -> None:
    """Off-screen PyVista renders of point fields of ``vtu`` (left out where PyVista
    cannot render: then a note says so)."""
    from .render import render_vtu

    for field, label, cmap in fields:
        png = render_vtu(vtu, field, ctx.path(f"surface_{field}.png"), label, cmap)
        if png is None:
            ctx.text(f"No surface render of {field} (PyVista is not installed or cannot render off-screen "
                     f"here); the field is in {ctx.rel(vtu)} for ParaView.", "note")
            return
        ctx.figure(png, f"Surface render (PyVista, off-screen) of the {label} on the outer surface, reference "
                        f"configuration; the field is also in {ctx.rel(vtu)} for ParaView.")


def gait_instant_stage(ctx) -> dict:
    """Scenario B barefoot: internal stress maps and per-tissue peaks."""
    from ..scenarios import gait_instant_model

    from .bone_config import searched_angles

    cfg = ctx.config["gait_instant"]
    mesh = load_mesh(ctx.out, ctx.inputs["subject"])
    angles, pose = searched_angles(ctx)
    ctx.text(pose)
    model = gait_instant_model(mesh, grf_N=tuple(cfg["grf"]), joint_angles=angles, increments=cfg["increments"])
    problem, res = _run(ctx, model)
    s = res.steps[-1]
    pts, cells = res.mesh["points"], res.mesh["cells"]
    tissue = np.asarray(res.mesh["tissue"]).astype(str)
    centroids = pts[cells].mean(axis=1)
    fields = {"von Mises stress (MPa)": s.cell["von_mises"],
              "hydrostatic pressure -I1/3 (MPa)": s.cell["pressure"],
              "max principal stress (MPa)": s.cell["principal"][:, 0],
              "max nominal strain (-)": s.cell["max_nominal_strain"]}
    soft = tissue != "bone"
    peaks = peak_table(run_peaks(res, mesh.landmarks))
    ctx.table("peaks", ["tissue", "quantity", "peak", "99th percentile", "where", "x mm", "y mm", "z mm",
                        "from pressure peak mm"],
              [[p["group"], p["quantity"], p["value"], p["percentile"], p["words"], *p["position"],
                p["pressure_peak_distance"]] for p in peaks if p["region"] is None],
              "Peak of each internal variable per tissue (I1/3 = tr(sigma)/3, the study's hydrostatic pressure: its "
              "most compressive value; -tr(sigma)/3 positive in compression), where it sits (nearest MTH or toe, "
              "depth in the tissue) in words and as the cell centroid (reference coordinates), the volume-weighted "
              "99th percentile over the tissue (a peak far above it sits at a single cell, e.g. next to a bone "
              "corner) and its distance from the peak plantar pressure.")
    c = s.summary["contacts"]
    floor = c.get("floor", next(iter(c.values())))
    ctx.text(f"GRF {tuple(cfg['grf'])} N (medio-lateral, antero-posterior, vertical); GRF balance "
             f"{s.summary.get('grf_balance_rel', float('nan')):.1e}, moment balance "
             f"{s.summary.get('moment_balance_rel', float('nan')):.1e}; peak plantar pressure "
             f"{1000.0 * floor['peak_pressure_MPa']:.0f} kPa (nodal), contact area {floor['contact_area_mm2']:.0f} mm^2.")
    # the section plane through the highest von Mises stress of the soft tissue
    vm = np.where(soft, np.asarray(fields["von Mises stress (MPa)"], float), -np.inf)
    y0 = float(centroids[int(np.argmax(vm)), 1])
    rigid = ~soft
    fig, axes = figures.new_figure(2, 2, size=(6.0, 4.0))
    for ax, (name, v), cmap in zip(axes.ravel(), fields.items(), ("viridis", "cividis", "plasma", "magma")):
        figures.cell_section(ax, pts, cells, v, y0, name, cmap=cmap, rigid=rigid)
        ax.set_title(name.split(" (")[0], fontsize=9)
    fig.suptitle(f"Sagittal section y = {y0:.1f} mm (through the peak von Mises stress of the soft tissue)", fontsize=10)
    ctx.figure(figures.save(fig, ctx.path("sections.png")),
               "Fig. 4.5-style sections: von Mises stress, hydrostatic pressure, max principal stress and max "
               "nominal strain in the cells cut by the plane (reference configuration; bones grey).")
    cf = s.contacts[next(iter(s.contacts))]
    fig, ax = figures.new_figure()
    figures.node_map(ax, pts[cf.nodes, :2], 1000.0 * cf.pressure, "contact pressure (kPa)")
    ax.set_title(f"plantar pressure, peak {1000.0 * cf.pressure.max():.0f} kPa", fontsize=9)
    ctx.figure(figures.save(fig, ctx.path("plantar_pressure.png")), "Plantar contact pressure on the floor.")
    _surface_renders(ctx, ctx.folder / f"{ctx.stage.key}_{len(res.steps)}_{s.name}.vtu",
                     [("von_mises", "von Mises stress (MPa, nodal average)", "viridis"),
                      ("contact_pressure", "contact pressure (MPa)", "plasma")])
    return {"peaks": peaks, "peak_pressure_kPa": 1000.0 * float(cf.pressure.max()),
            "joint_angles_deg": {j: float(np.degrees(a)) for j, a in angles.items()}}
