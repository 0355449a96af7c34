"""The twin with the bones free (issue 10): the truth run turns the bones on the joint
chain, and footfe's own registration of the warped label images must find those poses
within 0.1 mm (largest bone-node displacement error) and 0.2 deg (issue 10's test).
Measured at 8 mm, 1 mm images: 0.16-0.57 mm, 0.1-1.4 deg; 0.5 mm images: 0.085-0.30 mm,
0.07-1.3 deg (docs/inverse.md), so a strict xfail until the registration (or the images
it reads) is good enough."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from footfe.analysis.geometry import foot_nodes
from footfe.model.kinematics import rigid_displacements


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError, reason="registration on the twin's 1 mm warped labels: 0.16-0.57 mm, 0.1-1.4 deg "
                   "at 8 mm, 75 / 150 N (docs/inverse.md)")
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
