"""A small hand-made forefoot block for the scenario tests (mm): 24 x 16 x 10 mm soft
block (skin bottom layer, fat above), rigid MT2 box and PH2 box inside."""

import felupe as fem
import numpy as np

from footfe.materials.models import NeoHooke, Rigid
from footfe.mesh.core import FootMesh
from footfe.mesh.sets import add_standard_sets


def small_foot() -> FootMesh:
    box = fem.Cube(a=(0, 0, 0), b=(24, 16, 10), n=(13, 9, 6))
    c = box.points[box.cells].mean(axis=1)
    tissue = np.where(c[:, 2] < 2, "skin", "fat").astype(object)
    bone = np.full(len(c), "", dtype=object)
    in_y = (c[:, 1] > 6) & (c[:, 1] < 10) & (c[:, 2] > 4) & (c[:, 2] < 8)
    mt = in_y & (c[:, 0] < 14)
    ph = in_y & (c[:, 0] > 16) & (c[:, 0] < 22)
    tissue[mt | ph] = "bone"
    bone[mt], bone[ph] = "MT2", "PH2"
    mesh = FootMesh(box.points, box.cells, tissue.astype(str), bone.astype(str))
    landmarks = {"MT2_base_centre": [0.0, 8.0, 6.0], "MTH2_centre": [14.0, 8.0, 6.0]}
    return add_standard_sets(mesh, landmarks=landmarks)


MATERIALS = {"skin": NeoHooke(mu=0.2, D=2.0), "fat": NeoHooke(mu=0.05, D=8.0), "bone": Rigid()}



def curved_small_foot() -> FootMesh:
    """:func:`small_foot` with a bowl-shaped plantar surface: the bottom rises by
    ``0.02 ((x - 12)^2 / 4 + (y - 8)^2)`` mm (2 mm at the corners), fading to nothing at
    the top, so a total-contact top has something to follow."""
    flat = small_foot()
    p = flat.points.copy()
    rise = 0.02 * ((p[:, 0] - 12.0) ** 2 / 4 + (p[:, 1] - 8.0) ** 2)
    p[:, 2] += rise * (1.0 - p[:, 2] / 10.0)
    mesh = FootMesh(p, flat.cells, flat.tissue, flat.bone)
    landmarks = {"MT2_base_centre": [0.0, 8.0, 6.0], "MTH2_centre": [14.0, 8.0, 6.0]}
    return add_standard_sets(mesh, landmarks=landmarks)
