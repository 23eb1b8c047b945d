"""Construction planning: building plans, brick layout and bond, the build sequence.

Pure mathematics (no Diagram): :mod:`.plan` reads and validates a plan,
:mod:`.layout` lays courses of bricks with a stretcher bond, :mod:`.sequence`
turns them into checked pick-and-place and mortar moves. The simulation of a
build is :func:`cdpr_drake.diagrams.construction.simulate_build`.
"""

from cdpr_drake.construction.layout import Brick, Course, lay_bricks
from cdpr_drake.construction.plan import BrickSize, BuildingPlan, Opening, Wall, load_plan, plan_from_dict

__all__ = [
    "Brick",
    "BrickSize",
    "BuildingPlan",
    "Course",
    "Opening",
    "Wall",
    "lay_bricks",
    "load_plan",
    "plan_from_dict",
]
