"""A plate has a rounded rim by default (docs/solve.md, session 9), and a model on a
force-controlled plate gets no Newton step cap: the rim and the searched probes make the
40k MRI scenario converge without one, and the cap cost the 26k first level 3 iterations."""

from footfe.analysis import Job, compile
from footfe.model import Plate
from footfe.model.examples import plate_block_model


def test_a_force_controlled_plate_has_the_rounded_rim_and_no_step_cap():
    job = Job(compile(plate_block_model()))
    assert job.options.get("max_step") is None
    plate = next(i for i in job.problem.items if getattr(i, "name", "") == "plate")
    assert plate.edge_radius == Plate().edge_radius == 1.0
