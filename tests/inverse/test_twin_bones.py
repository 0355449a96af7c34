"""The twin with the bones free (issue 10): the truth run turns the bones on the joint
chain, and footfe's own registration of the warped images must find those poses within
0.1 mm (largest bone-node displacement error) and 0.2 deg (issue 10's test).

The registration reads the label masks for a start and refines each pose on the objective
images inside the bone; the loaded objective images are resampled with cubic B-splines
(``phantom_twin(interpolation=3)``, the default): with the trilinear warp the bone's interior is blurred by an amount
that varies with the sub-voxel offset, and an exact rigid motion resampled that way
registers 0.09 mm / 0.29 deg off; and every voxel of an imaged bone moves exactly with the
bone (``rigid_regions=True``, the default, :class:`footfe.studies.twin.TwinRender`), where
the spline alone bends the bones' outer 1 mm (docs/inverse.md). Measured (session 8,
without the surface control points the test needed before): 0.002-0.013 mm,
0.002-0.063 deg (session 7, surface points and the spline's bend: 0.004-0.030 mm,
0.01-0.15 deg)"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from footfe.analysis.geometry import foot_nodes
from footfe.model.kinematics import rigid_displacements


@pytest.mark.slow
def test_registration_recovers_the_free_bones_of_the_truth_run():
    from footfe.studies.twin import phantom_twin

    tw = phantom_twin(element_size=8.0, loads_N=(75.0, 150.0), bones="free")
    nodes = foot_nodes(tw.mesh).bone_nodes
    moved = 0.0
    for registered, truth in zip(tw.poses, tw.truth_poses):
        assert set(truth) <= set(registered)
        for b, tp in truth.items():
            rp = registered[b]
            X = tw.mesh.points[nodes[b]]
            want = rigid_displacements(X, tp.rotation, tp.centre, tp.translation)
            got = rigid_displacements(X, rp.rotation, rp.centre, rp.translation)
            moved = max(moved, float(np.linalg.norm(want, axis=1).max()))
            assert np.linalg.norm(got - want, axis=1).max() < 0.1, b
            err = Rotation.from_rotvec(rp.rotation) * Rotation.from_rotvec(tp.rotation).inv()
            assert np.degrees(err.magnitude()) < 0.2, b
    assert moved > 0.5  # the truth's bones did move (mm)
