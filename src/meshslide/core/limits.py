"""The bounds on a slide's work, which the space, the slide in parts and the fold-free
flow share: every long move is refused with these limits named, never run without end."""

__all__ = ["MAX_WALK_FACES", "MAX_SLIDE_EDGES", "MAX_STEPS", "AUTO_STEP_EDGES"]

# Faces a single located point may cross beyond its 1-ring before it stops.
MAX_WALK_FACES = 4096
# The farthest a slide may carry a vertex, in edge lengths of its region (the mean
# radius of the active vertices' 1-ring charts), and the most parts a slide may be made
# in.  A located point walks at most MAX_WALK_FACES faces, and a slide in parts takes
# one for every AUTO_STEP_EDGES edge lengths, so together they bound a slide's work by
# its region: at most MAX_STEPS traced parts of each active vertex.
MAX_SLIDE_EDGES = 4096.0
MAX_STEPS = 1024
# "auto": one part for every this many edge lengths of the longest vertex displacement.
# One part (the vertex's own chart) is accurate well beyond this (docs/algorithm.md,
# measurements behind the kernels); the parts make long slides converge on any surface.
AUTO_STEP_EDGES = 4.0
