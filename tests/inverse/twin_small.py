"""A small twin experiment for the identification tests (mm, N, MPa): the hand-made foot
block of tests/studies/small_foot.py under one plate load, a smooth synthetic intensity
field as the unloaded image, and the loaded image made by warping it with the FE
displacements of the true parameters."""

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "studies"))
sys.path.insert(0, str(HERE.parent / "analysis"))
from seam_models import plate_model  # noqa: E402
from small_foot import small_foot  # noqa: E402

from footfe.analysis import compile  # noqa: E402
from footfe.imaging import DisplacementField, Image  # noqa: E402
from footfe.inverse import ForwardModel, IntensityObjective, ParameterSpace  # noqa: E402

NAMES = ("skin.mu", "fat.mu")
TRUTH = np.array([0.2, 0.05])  # the seam models' Ogden skin and fat (MPa)
START = [0.45, 0.11]
SPACE = ParameterSpace(NAMES, (1e-3, 1e-3), (0.02, 0.005), (2.0, 0.5))
OPTIONS = {"rtol_force": 1e-10}


def field(P) -> np.ndarray:
    """The smooth intensity ``F`` at points (..., 3) mm: sines of wavelengths 16-28 mm."""
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    return np.sin(2 * np.pi * x / 28) + np.cos(2 * np.pi * y / 22) + 1.5 * np.sin(2 * np.pi * z / 16) \
        + 0.5 * np.sin(2 * np.pi * (x + z) / 20)


def grid(h: float = 0.25) -> np.ndarray:
    """Voxel centres (nx, ny, nz, 3) over the block and a 3 mm margin."""
    ax = [np.arange(-3, 27 + h, h), np.arange(-3, 19 + h, h), np.arange(-3, 13 + h, h)]
    return np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)


def twin(loads=(4.0,)):
    """``(forward, objective, space)`` of the twin experiment."""
    foot = small_foot()
    problem = compile(plate_model(foot, loads=loads))
    truth = ForwardModel(problem, list(NAMES), sensitivities=False, options=OPTIONS).solve(TRUTH)
    assert truth.ok, truth.reason
    n = len(foot.points)
    # I0 = F on the grid; the loaded image at x is F(X) with X + u(X) = x (the FE field
    # inverted, footfe.imaging.warp), F evaluated exactly rather than resampled
    ref = reference()
    obj = IntensityObjective(ref, foot.points, render(ref, [u[:n] for u in truth.u]))
    return ForwardModel(problem, list(NAMES), options=OPTIONS), obj, SPACE


def reference() -> Image:
    """The unloaded image: ``F`` on :func:`grid`."""
    P = grid()
    h = P[1, 0, 0, 0] - P[0, 0, 0, 0]
    return Image(field(P), (h, h, h), tuple(P[0, 0, 0]))


def render(reference, displacements, points=None):
    """The twin's loaded images for the nodal displacements (mm) of each level: ``F`` at
    the pre-image of every voxel of ``reference``'s grid under the FE field (inverted,
    :meth:`DisplacementField.from_mesh`), ``F`` evaluated exactly rather than resampled;
    the render of :class:`footfe.inverse.MethodBias` for this twin (``points``: unused)."""
    foot = small_foot()
    n = len(foot.points)
    P = reference.index_to_physical(np.indices(reference.shape).reshape(3, -1).T)
    out = []
    for u in displacements:
        X, _ = DisplacementField.from_mesh(foot.points, np.asarray(u)[:n], foot.cells, spacing=0.5,
                                           margin=2.0).inverse_map(P)
        out.append(Image(field(X).reshape(reference.shape), reference.spacing, reference.origin))
    return out


if __name__ == "__main__":  # the resume test's writer: identify into the store given as argv[1]
    from footfe.inverse import EvaluationStore
    from footfe.inverse.identify import identify

    fm, obj, space = twin()
    with EvaluationStore(sys.argv[1], "twin-small", list(NAMES)) as st:
        identify(fm, obj, space, start=START, store=st, max_evaluations=40)
