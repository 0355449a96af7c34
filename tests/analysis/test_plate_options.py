"""A model on a force-controlled plate gets the plate's Newton step cap and a rounded
rim (docs/solve.md, session 9); a displacement-controlled plate, and the model's own
solver options, decide otherwise."""

import dataclasses

from footfe.analysis import Job, compile
from footfe.analysis.job import PLATE_OPTIONS
from footfe.model import Plate
from footfe.model.examples import plate_block_model


def test_a_force_controlled_plate_gets_the_step_cap_and_the_rounded_rim():
    model = plate_block_model()
    job = Job(compile(model))
    assert {k: job.options[k] for k in PLATE_OPTIONS} == PLATE_OPTIONS
    plate = next(i for i in job.problem.items if getattr(i, "name", "") == "plate")
    assert plate.edge_radius == Plate().edge_radius == 1.0
    own = dataclasses.replace(model, solver={"max_step": None})
    assert Job(compile(own)).options["max_step"] is None
