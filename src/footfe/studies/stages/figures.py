"""Figures of the study stages (matplotlib, Agg backend: no display needed; mm, MPa).

Every figure has a legend or colour bar for each contour, curve and colour it shows.

* :func:`new_figure` / :func:`save` -- one figure, written as PNG and closed;
* :func:`label_overlay` -- image slices with the label map over them and a legend of
  the tissues and bones, plus the mesh outline cut by the same plane;
* :func:`model_overlay` -- model vs loaded image: loaded slices with their labels and the
  deformed mesh's outline and tissue interfaces (one panel per level and plane);
* :func:`mesh_view` -- the mesh's outer surface coloured by tissue (3D, with legend);
* :func:`cell_section` -- the cells cut by a plane ``y = y0`` drawn in the x-z plane and
  coloured by an element field (colour bar), bones grey;
* :func:`node_map` -- nodal values at reference (x, y) positions, e.g. contact pressure.

Example
-------
>>> import numpy as np, tempfile, pathlib
>>> fig, ax = new_figure()
>>> _ = ax.plot([0, 1], [0, 1], label="line"); _ = ax.legend()
>>> save(fig, pathlib.Path(tempfile.mkdtemp()) / "f.png").stat().st_size > 1000
True
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["TISSUE_COLOURS", "cell_section", "label_overlay", "mesh_view", "model_overlay", "new_figure",
           "node_map", "save"]

#: One colour per tissue (bones share one), used in every figure.
TISSUE_COLOURS = {"skin": "#e6a57e", "fat": "#f2d15a", "muscle": "#c0392b", "toe": "#8e6bbf", "bone": "#d9d9d9",
                  "mat": "#5dade2"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_figure(nrows: int | None = None, ncols: int = 1, size=(6.4, 4.2)):
    """A figure and its axes (``size`` per panel, inches): one Axes when called without
    ``nrows``, else a (nrows, ncols) array of them."""
    plt = _plt()
    grid = nrows is not None
    nrows = nrows or 1
    fig, axes = plt.subplots(nrows, ncols, figsize=(size[0] * ncols, size[1] * nrows), squeeze=not grid)
    return fig, axes


def save(fig, path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG (tight layout) and close it."""
    plt = _plt()
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


#: Mesh outlines over the slices: (colour, line width, legend), inner interfaces first.
_OUTLINES = (("yellow", 0.6, "mesh tissue interfaces"), ("red", 0.9, "mesh outer surface"))


def _extent(img, a: int, b: int) -> list[float]:
    o, s, n = np.asarray(img.origin), np.asarray(img.spacing), img.shape
    return [o[a] - s[a] / 2, o[a] + (n[a] - 0.5) * s[a], o[b] - s[b] / 2, o[b] + (n[b] - 0.5) * s[b]]


def _tissue_colours(labels, table):
    """(tissues present, label -> colour index, colour map) of a label image."""
    from matplotlib.colors import ListedColormap

    tissue_of = {0: None}
    for lab in np.unique(labels.array):
        if lab:
            tissue_of[int(lab)] = table.tissue_of(int(lab))
    tissues = [t for t in TISSUE_COLOURS if t in tissue_of.values()]
    index = np.zeros(int(labels.array.max()) + 1, dtype=int)
    for lab, t in tissue_of.items():
        if t is not None:
            index[lab] = tissues.index(t) + 1
    return tissues, index, ListedColormap([(0, 0, 0, 0)] + [TISSUE_COLOURS[t] for t in tissues])


def _slice_panel(ax, image, labels, colours, axis: int, pos: float, mesh=None, vmax=None) -> float:
    """One panel: the slice of ``image`` nearest ``pos`` (mm along ``axis``) in grey, the
    labels over it and the mesh outline cut by the same plane; returns the slice position."""
    from matplotlib.collections import LineCollection

    from ...phantom.montage import plane_sections

    tissues, index, cmap = colours
    idx = int(np.clip(np.rint((pos - image.origin[axis]) / image.spacing[axis]), 0, image.shape[axis] - 1))
    a, b = [c for c in range(3) if c != axis]
    vmax = vmax or float(np.percentile(image.array, 99.5)) or 1.0
    ax.imshow(np.take(image.array, idx, axis=axis).T, origin="lower", cmap="gray", vmin=0, vmax=vmax,
              extent=_extent(image, a, b), interpolation="nearest")
    lab = index[np.take(labels.array, idx, axis=axis)]
    ax.imshow(lab.T, origin="lower", cmap=cmap, vmin=0, vmax=len(tissues), alpha=0.45,
              extent=_extent(labels, a, b), interpolation="nearest")
    at = float(image.origin[axis] + idx * image.spacing[axis])
    if mesh is not None:
        for segments, (colour, width, _) in zip(plane_sections(mesh, axis, at)[::-1], _OUTLINES):
            ax.add_collection(LineCollection(segments, colors=colour, linewidths=width), autolim=False)
    ax.set(xlabel=f"{'xyz'[a]} (mm)", ylabel=f"{'xyz'[b]} (mm)")
    return at


def _finish(fig, axes, used: int, handles, title: str, path) -> Path:
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    for ax in axes[used:]:
        ax.axis("off")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    plt = _plt()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def label_overlay(path, image, labels, table, planes, mesh=None, title: str = "") -> Path:
    """Slices of ``image`` (grey) with the ``labels`` (coloured, semi-transparent) and the
    mesh outline over them; ``planes`` is a list of ``(name, axis, physical position mm)``.
    The legend names every tissue colour and both outline colours."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    colours = _tissue_colours(labels, table)
    ncol = 2 if len(planes) > 2 else len(planes)
    fig, axes = new_figure(int(np.ceil(len(planes) / ncol)), ncol, size=(5.2, 3.6))
    axes = np.atleast_1d(axes).ravel()
    vmax = float(np.percentile(image.array, 99.5)) or 1.0
    for ax, (name, axis, pos) in zip(axes, planes):
        at = _slice_panel(ax, image, labels, colours, axis, pos, mesh, vmax)
        ax.set_title(f"{name}: {'xyz'[axis]} = {at:.1f} mm")
    handles = [Patch(color=TISSUE_COLOURS[t], alpha=0.7, label=f"label: {t}") for t in colours[0]]
    if mesh is not None:
        handles += [Line2D([], [], color=c, label=text) for c, _, text in _OUTLINES]
    return _finish(fig, axes, len(planes), handles, title, path)


def model_overlay(path, panels, table, title: str = "") -> Path:
    """Model vs loaded image: per panel the loaded image slice (grey) with its labels
    (coloured) and the *deformed* mesh's outline and tissue interfaces cut by the same
    plane, plus the plate as a dashed line where given.

    ``panels``: dicts with ``title``, ``image``, ``labels`` (the loaded images), ``mesh``
    (a FootMesh at the deformed node positions), ``axis``, ``position`` (mm) and optional
    ``plate`` (its height, mm along z; drawn in sagittal and coronal panels); ``ncols`` in
    the first panel sets the panels per row (default 2, e.g. one row per load level). The
    legend names the image labels, the model's two outline kinds and the plate."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    colours = _tissue_colours(panels[0]["labels"], table)
    ncol = min(len(panels), int(panels[0].get("ncols", 2)))
    fig, axes = new_figure(int(np.ceil(len(panels) / ncol)), ncol, size=(5.0, 3.4))
    axes = np.atleast_1d(axes).ravel()
    vmax = float(np.percentile(panels[0]["image"].array, 99.5)) or 1.0
    plate = False
    for ax, pn in zip(axes, panels):
        axis = pn["axis"]
        at = _slice_panel(ax, pn["image"], pn["labels"], colours, axis, pn["position"], pn["mesh"], vmax)
        if pn.get("plate") is not None and axis != 2:
            ax.axhline(pn["plate"], color="#00bcd4", ls="--", lw=1.0)
            plate = True
        ax.set_title(f"{pn['title']}: {'xyz'[axis]} = {at:.1f} mm", fontsize=9)
    handles = [Patch(color=TISSUE_COLOURS[t], alpha=0.7, label=f"loaded image label: {t}") for t in colours[0]]
    handles += [Line2D([], [], color=c, label=f"model: {text.replace('mesh ', '')} (deformed)")
                for c, _, text in _OUTLINES]
    if plate:
        handles.append(Line2D([], [], color="#00bcd4", ls="--", label="model: plate surface"))
    return _finish(fig, axes, len(panels), handles, title, path)


def _boundary_faces(cells: np.ndarray):
    """Outer quads of a hexahedral mesh and the cell owning each."""
    faces = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    quads = cells[:, faces].reshape(-1, 4)
    owner = np.repeat(np.arange(len(cells)), 6)
    key = np.sort(quads, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = counts[inv.reshape(-1)] == 1
    return quads[once], owner[once]


def mesh_view(path, points, cells, tissue, title: str = "") -> Path:
    """The outer surface of a hexahedral mesh, faces coloured by tissue, seen from
    below-medial and from above-lateral, with a legend of the tissues."""
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    plt = _plt()
    quads, owner = _boundary_faces(np.asarray(cells))
    tis = np.asarray(tissue).astype(str)[owner]
    colours = np.array([TISSUE_COLOURS.get(t, "#999999") for t in tis])
    fig = plt.figure(figsize=(11, 4.8))
    P = np.asarray(points)
    lo, hi = P[np.unique(quads)].min(axis=0), P[np.unique(quads)].max(axis=0)
    for k, (elev, azim, name) in enumerate(((-35, -60, "plantar-medial view"), (30, 120, "dorsal-lateral view"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.add_collection3d(Poly3DCollection(P[quads], facecolors=colours, edgecolors="k", linewidths=0.1))
        ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1]); ax.set_zlim(lo[2], hi[2])  # noqa: E702
        ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-9)))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (mm)", fontsize=7); ax.set_ylabel("y (mm)", fontsize=7); ax.set_zlabel("z (mm)", fontsize=7)  # noqa: E702
        ax.tick_params(labelsize=6)
        ax.set_title(name, fontsize=9)
    present = [t for t in TISSUE_COLOURS if t in set(tis)]
    fig.legend(handles=[Patch(color=TISSUE_COLOURS[t], label=t) for t in present], loc="lower center",
               ncol=len(present), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def cell_section(ax, points, cells, values, y0: float, label: str, cmap: str = "viridis", rigid=None):
    """Draw the cells whose y-range holds ``y0`` as their x-z outline (convex hull of the
    8 nodes) coloured by ``values`` (NaN / ``rigid`` cells grey); adds a colour bar."""
    from matplotlib.collections import PolyCollection
    from scipy.spatial import ConvexHull

    P = np.asarray(points)[np.asarray(cells)]
    cut = (P[:, :, 1].min(axis=1) <= y0) & (P[:, :, 1].max(axis=1) >= y0)
    polys, vals = [], []
    v = np.asarray(values, dtype=float)
    for c in np.flatnonzero(cut):
        xz = P[c][:, [0, 2]]
        try:
            hull = ConvexHull(xz)
        except Exception:  # a cell flat in x-z draws nothing
            continue
        polys.append(xz[hull.vertices])
        vals.append(v[c] if rigid is None or not rigid[c] else np.nan)
    vals = np.asarray(vals)
    ok = np.isfinite(vals)
    import matplotlib.pyplot as plt

    if (~ok).any():
        ax.add_collection(PolyCollection([p for p, o in zip(polys, ok) if not o], facecolors="#bdbdbd",
                                         edgecolors="k", linewidths=0.2, label="bone (rigid)"))
    pc = PolyCollection([p for p, o in zip(polys, ok) if o], array=vals[ok], cmap=cmap, edgecolors="k",
                        linewidths=0.2)
    ax.add_collection(pc)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)", fontsize=8)
    ax.set_ylabel("z (mm)", fontsize=8)
    plt.colorbar(pc, ax=ax, label=label, shrink=0.8)
    if (~ok).any():
        ax.legend(loc="upper left", fontsize=7)
    return pc


def node_map(ax, xy, values, label: str, cmap: str = "plasma"):
    """Nodal values at (x, y) positions (mm) as coloured dots with a colour bar (nodes
    with no positive value as small grey dots)."""
    import matplotlib.pyplot as plt

    xy, v = np.asarray(xy), np.asarray(values, dtype=float)
    on = v > 0
    ax.scatter(xy[~on, 0], xy[~on, 1], s=6, color="#d0d0d0", label="no contact")
    order = np.argsort(v[on])  # the highest values drawn last, on top
    sc = ax.scatter(xy[on, 0][order], xy[on, 1][order], c=v[on][order], cmap=cmap, s=16, vmin=0.0,
                    vmax=max(float(v.max()), 1e-12), edgecolors="none")
    ax.legend(loc="lower right", fontsize=7, markerscale=1.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm, posterior -> anterior)", fontsize=8)
    ax.set_ylabel("y (mm)", fontsize=8)
    plt.colorbar(sc, ax=ax, label=label, shrink=0.8)
    return sc
