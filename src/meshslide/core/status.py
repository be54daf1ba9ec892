"""The one vocabulary of outcomes, for a vertex's slide and for every walk the kernels make
(a normal curve, a traced step): small ints, so that kernels return and store them."""

STATUS_OK = 0  # landed where its displacement reached; a curve arrived
STATUS_BOUNDARY = 1  # stopped on, or slid along, an open boundary
STATUS_STALLED = 2  # stopped short: out of its face or length budget, or a fold in its chart
STATUS_DEGENERATE = 3  # a normal curve with no plane: the target along the normal, or a zero normal
STATUS_STUCK = -1  # a traced step that points out of the face it starts on (never in a result)
STATUS_CORNER = -2  # a traced step that left its face by a corner before its end, stopped there (never in a result)

__all__ = ["STATUS_OK", "STATUS_BOUNDARY", "STATUS_STALLED", "STATUS_DEGENERATE", "STATUS_STUCK", "STATUS_CORNER"]
