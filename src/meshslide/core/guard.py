"""The fold guard: no step of a fold-free slide (or gather) turns a face over.

A mesh cannot always follow a smooth field of steps: a sliver (the koala's, of height
0.07 of its longest edge) turns over when its corners' traced steps differ by a tenth of
an edge; the flow bunches the skin in front of the handle (a snowplow) until its faces
are thin; where the region wraps round a tight feature, shortest geodesics to
neighbouring vertices pass either side of it and carry the frame up to 180° apart.  So
every step is tested (:class:`FaceTest`): a face turns over when its area against the
surface's normals where its corners lie goes to or below zero, as
``SlideResult.quality`` measures it, or when more than ``n - 3`` of its corners turn
reflex.  Where a step would turn a face over, :func:`guard` mends it, in this order:

1. *smoothing*: each movable corner of those faces takes the mean of their mean steps;
2. *patches*: those faces, joined where they meet, each move as one piece;
3. *the line search*: their corners' steps are taken back by halves, down to none (as
   injectivity-preserving parameterizations do), a handle's last.

:func:`guarded_step` keeps the handles on their path: where only a handle's step would
mend a face, the whole step is taken shorter instead (the flow's step size, adapted),
and only the shortest may hold a handle back.  The vertices the guard touched are
reported (``SlideResult.held``).

This module holds no kernel (its array work is numpy's and the kernels' of
:mod:`~meshslide.core.flow_step`), so its rules can change without recompiling any.
"""

from __future__ import annotations

import numpy as np

from .flow_step import face_corners, flow_step, home_of, touched_faces, turned_corners
from .reproject import reproject, state_after
from .result import SlideResult

__all__ = ["FaceTest", "guard", "guarded_step", "radial", "KEEP_CORNER_AREA", "GUARD_SMOOTHINGS", "GUARD_PATCHES",
           "GUARD_HALVINGS", "GUARD_ROUNDS", "STEP_HALVINGS"]

# A corner triangle counts as reflex below this fraction of its area on the input mesh: a
# corner at zero area would turn over at the next step.
KEEP_CORNER_AREA = 0.001
# The rounds of smoothing the steps of the faces that would turn over: 4 put the handle
# about where 16 do, at a fraction of the cost (docs/algorithm.md, measurements behind the kernels).
GUARD_SMOOTHINGS = 4
# The rounds of moving the faces that would turn over as patches.
GUARD_PATCHES = 8
# The line search on a guarded vertex's step: halved this many times, then no step.
GUARD_HALVINGS = 4
# The line search's rounds before a step is given up (not taken at all).
GUARD_ROUNDS = 24
# A step the guard cannot mend without holding a handle back is taken at half its
# length, down to 2^-STEP_HALVINGS of it (then the guard may hold the handle).
STEP_HALVINGS = 3


class FaceTest:
    """Which faces round a step's region the step turns over, tested again only where it
    changes.

    The faces round the region's vertices ``act``, their corners and their orientations
    before the step (at ``state``) and on the input (``home``: the vertices' own places)
    are computed once a step; a guard's round that changes some vertices tests only the
    faces round them again (:meth:`update`).  ``mask`` is the faces (of :attr:`faces`)
    that the step as it now is turns over.
    """

    def __init__(self, reference, state, act, home):
        t = reference.topology
        self.reference = reference
        self.faces = touched_faces(reference, act)
        self.sizes = t.face_offsets[self.faces + 1] - t.face_offsets[self.faces]
        self.start = np.concatenate([[0], np.cumsum(self.sizes)[:-1]]).astype(np.int64)
        self.owner = face_corners(reference, self.faces)[1]
        rest = turned_corners(reference, reference.vertices, home[0], home[1], self.faces)[0]
        cb, self.fb = turned_corners(reference, state[0], state[1], state[2], self.faces)
        self.floor = KEEP_CORNER_AREA * np.abs(rest)
        low_b = np.bincount(self.owner, cb <= self.floor, self.faces.size)
        # A face stays a simple polygon the right way up: of an n-gon's corners at most
        # n - 3 may be reflex (at or below their floor): none of a triangle's, one of a
        # quad's (a dart; two make a bow tie, one corner past the opposite side).  The
        # flow's own compression round the handle makes quads of a real mesh reflex at
        # one corner (Spot, |d| = 2 r: 19 to 29 corners, the same with 24 or 48 steps),
        # so a reflex corner is no fold; a face already worse (from a paper's slide) may
        # not get worse.
        self.allow = np.maximum(self.sizes - 3, low_b)
        self.mask = np.zeros(self.faces.size, bool)

    def test(self, after, sub=None) -> np.ndarray:
        """Whether each face (of ``faces[sub]``, all by default) is turned over at ``after``."""
        if sub is None:
            sub = np.arange(self.faces.size)
            corner, owner = np.arange(self.owner.size), self.owner
        else:
            n = self.sizes[sub]
            owner = np.repeat(np.arange(sub.size), n)
            corner = np.repeat(self.start[sub], n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))
        ca, fa = turned_corners(self.reference, after[0], after[1], after[2], self.faces[sub])
        low_a = np.bincount(owner, ca <= self.floor[corner], sub.size)
        return (low_a > self.allow[sub]) | ((fa <= 0) & (fa < self.fb[sub]))

    def reset(self, after) -> np.ndarray:
        """Test every face at ``after``; the faces turned over."""
        self.mask = self.test(after)
        return self.faces[self.mask]

    def around(self, vertices) -> np.ndarray:
        """The indices (into :attr:`faces`) of the faces round ``vertices``."""
        return np.searchsorted(self.faces, touched_faces(self.reference, vertices))

    def update(self, after, vertices, mask=None) -> np.ndarray:
        """Test again the faces round ``vertices`` (which moved) at ``after``; the faces turned
        over.  ``mask``: update that copy of a mask instead of :attr:`mask`."""
        mask = self.mask if mask is None else mask
        sub = self.around(vertices)
        mask[sub] = self.test(after, sub)
        return self.faces[mask]


def _patches(corner_vertex, owner, n_faces):
    """The connected patches of some faces (faces meet at a vertex): their distinct
    vertices, sorted (``members``), and the patch each belongs to (``label``, 0 ..)."""
    members, cv = np.unique(corner_vertex, return_inverse=True)
    label = np.arange(members.size)
    while True:
        face_label = np.full(n_faces, members.size)
        np.minimum.at(face_label, owner, label[cv])
        new = label.copy()
        np.minimum.at(new, cv, face_label[owner])
        if np.array_equal(new, label):
            break
        label = new
    return np.unique(label, return_inverse=True)[1], members


def _move_patches(reference, state, new_state, act, local, is_handle, fixed, patch):
    """The state with every patch of faces moved as one: its vertices (not on a boundary)
    translated in space by the mean of their traced moves (a vertex outside the region
    counts as still; a handle's move where the patch holds one) and put back on the
    reference at the closest point near where the patch's moves landed.  Returns the new
    state and the region's (local) ids it moved."""
    P = state[0]
    pf = np.flatnonzero(patch)
    pc, powner = face_corners(reference, pf)
    label, members = _patches(reference.topology.face_vertices[pc], powner, pf.size)
    i = local[members]
    inside = i >= 0
    move = new_state[0][members] - P[members]
    move[~inside] = 0.0
    n_patch = label.max(initial=-1) + 1
    mean = np.stack([np.bincount(label, move[:, k], n_patch) for k in range(3)], axis=1)
    mean /= np.bincount(label, minlength=n_patch)[:, None]
    hp = inside & is_handle[np.maximum(i, 0)]
    mean[label[hp]] = move[hp]
    go = inside & ~fixed[np.maximum(i, 0)]
    v = members[go]
    X = P[v] + mean[label[go]]
    # Seeds: where the vertex lies now, and where its own traced move landed.
    seeds = np.stack([state[1][v], new_state[1][v]], axis=1).reshape(-1)
    face, coords, _ = reproject(reference, X, np.arange(0, 2 * v.size + 1, 2), seeds, 2)
    return state_after(new_state, v, reference.evaluate(face, coords), face, coords), i[go]


def guard(reference, state, space, targets, dp, back, new_state, test: FaceTest, hold_handles=True, located=None):
    """The guard of one step of ``space``'s vertices from ``state`` (``back``, ``new_state``:
    the step as traced): where it would turn a face over, the steps of the faces that
    turn are smoothed, then those faces move as patches, then their steps are taken back
    by halves, down to none.

    Smoothing pushes the vertices in front of the handle along with it, where the flow
    compresses the skin, rather than holding them in its way (which would turn the faces
    between them and the handle over next, until the handle itself is held); at the rim
    it shrinks a moving corner's step toward its still neighbours'.  A small patch moving
    as one does not fold, so patches mend a fold where the field varies too fast at the
    faces' scale (a sliver whose corners' traced moves diverge, a face thin from the
    flow's compression).  In the line search the handles give way last; with
    ``hold_handles=False`` they do not give way at all, and where only a handle's step
    would mend a face the guard returns None.  ``located``: the places the traced step took
    from the space's slide for these ``targets`` (:func:`~meshslide.core.flow_step.flow_step`),
    if it kept them.

    Returns the step's result and state, the (A, 3) steps taken and which vertices the
    guard changed; or None.
    """
    bad = test.reset(new_state)
    changed = np.zeros(space.active.size, bool)
    if bad.size == 0:
        return back, new_state, dp, changed
    roles = _Roles(reference, space)
    # The places the space's own slide gives the boundary's vertices, kept for the guard's
    # rounds: their targets do not change within one guard.
    located = {} if located is None else located
    back, new_state, dp, bad = _smooth(reference, state, space, targets, dp, back, new_state, test, roles, changed, bad,
                                       located)
    if bad.size == 0:
        return back, new_state, dp, changed
    patched = _patch(reference, state, space, dp, back, new_state, test, roles, changed, bad)
    if patched is not None:
        return patched
    return _line_search(reference, state, space, targets, dp, back, new_state, test, roles, changed, hold_handles,
                        located)


class _Roles:
    """What each of a space's active vertices may do in the guard: its place in the active
    set (``local``, by vertex id), whether it is a handle, on a boundary (``fixed``), or
    free to have its step smoothed (``movable``)."""

    def __init__(self, reference, space):
        act = space.active
        self.local = np.full(reference.n_vertices, -1)
        self.local[act] = np.arange(act.size)
        self.is_handle = np.zeros(act.size, bool)
        self.is_handle[self.local[np.asarray(space.handles)]] = True
        self.fixed = reference.topology.boundary_vertex[act]
        self.movable = ~(self.is_handle | self.fixed)


def _smooth(reference, state, space, targets, dp, back, new_state, test, roles, changed, bad, located):
    """Each movable corner of a face that would turn over takes the mean of those faces'
    mean steps (a vertex outside the region counting as still) and is traced again, up to
    ``GUARD_SMOOTHINGS`` times: the step's result and state, the steps and the faces still
    turned over (none: mended)."""
    act = space.active
    tp = reference.topology
    local = roles.local
    ones = np.ones(act.size)
    step = dp.copy()
    for _ in range(GUARD_SMOOTHINGS):
        bc, bo = face_corners(reference, bad)
        i = local[tp.face_vertices[bc]]
        inside = i >= 0
        vals = np.where(inside[:, None], step[np.maximum(i, 0)], 0.0)
        count = np.bincount(bo, minlength=bad.size)[:, None]
        means = np.stack([np.bincount(bo, vals[:, c], bad.size) for c in range(3)], axis=1) / count
        sel = inside & roles.movable[np.maximum(i, 0)]
        acc = np.zeros((act.size, 3))
        n = np.zeros(act.size)
        np.add.at(acc, i[sel], means[bo[sel]])
        np.add.at(n, i[sel], 1.0)
        redo = np.flatnonzero(n > 0)
        if redo.size == 0:
            break
        step[redo] = acc[redo] / n[redo, None]
        changed[redo] = True
        back, new_state = flow_step(reference, state, space, targets, step, ones, prev=(back, new_state), redo=redo,
                                     located=located)
        bad = test.update(new_state, act[redo])
        if bad.size == 0:
            break
    return back, new_state, step, bad


def _patch(reference, state, space, dp, back, traced, test, roles, changed, bad):
    """The faces the step turns over, joined where they meet, each move as one piece,
    translated in space by the mean of their vertices' traced moves (a handle's, where a
    patch holds one) and put back on the surface; the faces that then turn over join the
    patches, up to ``GUARD_PATCHES`` times.  The guard's result where that mends every
    face, else None."""
    act = space.active
    patch = np.zeros(reference.topology.face_offsets.size - 1, bool)
    for _ in range(GUARD_PATCHES):
        before = patch.sum()
        patch[bad] = True
        if patch.sum() == before:
            break  # the patches as they are did not mend these faces: the line search must
        moved_state, moved = _move_patches(reference, state, traced, act, roles.local, roles.is_handle, roles.fixed, patch)
        bad = test.update(moved_state, act[moved], test.mask.copy())
        if bad.size == 0:
            changed[moved] = True
            P = moved_state[0]
            step = dp.copy()
            step[moved] = P[act[moved]] - state[0][act[moved]]  # as a chord: the patch's translation
            res = SlideResult(P[act], act, moved_state[1][act], moved_state[2][act], space.falloff, step,
                              back.status, back.walked, reference, base=state[0])
            return res, moved_state, step, changed
    return None


def _line_search(reference, state, space, targets, dp, back, new_state, test, roles, changed, hold_handles,
                 located):
    """The steps of the vertices of every face still turned over halved, ``GUARD_HALVINGS``
    times, then set to none (those vertices keep their place exactly), a face's other
    corners before its handle: the guard's result, or None where ``hold_handles`` is False
    and only a handle's step is left to take back."""
    act = space.active
    tp = reference.topology
    local, is_handle = roles.local, roles.is_handle
    bad = test.faces[test.mask]
    t = np.ones(act.size)
    smallest = 0.5 ** GUARD_HALVINGS
    # Each round takes back at least one vertex's step, and a face whose moving corners
    # all keep their place is as it was, so the rounds would end; but each held vertex
    # can turn the faces of its moving neighbours, so the rounds could run long.  After
    # GUARD_ROUNDS the step is not taken at all: nothing moves, nothing turns, and the
    # next step tries again from there.
    for _ in range(GUARD_ROUNDS):
        bad_corners, bad_owner = face_corners(reference, bad)
        i = local[tp.face_vertices[bad_corners]]
        live = (i >= 0) & (t[np.maximum(i, 0)] > 0)
        # Per bad face, its moving corners other than a handle; the handle if none is left.
        others = live & ~is_handle[np.maximum(i, 0)]
        has_other = np.zeros(bad.size, bool)
        has_other[bad_owner[others]] = True
        if not hold_handles and not has_other.all():
            return None  # a face's only step left to take back is a handle's
        pick = np.where(has_other[bad_owner], others, live)
        i = np.unique(i[pick])
        if i.size == 0:
            break
        t[i] = np.where(t[i] > smallest, t[i] * 0.5, 0.0)
        changed[i] = True
        back, new_state = flow_step(reference, state, space, targets, dp, t, prev=(back, new_state), redo=i,
                                     located=located)
        bad = test.update(new_state, act[i])
        if bad.size == 0:
            break
    else:
        if not hold_handles:
            return None
        t[:] = 0.0
        changed[:] = True
        back, new_state = flow_step(reference, state, space, targets, dp, t)
    return back, new_state, dp * t[:, None], changed


def guarded_step(reference, state, space, targets, dp, back, new_state, home, located=None):
    """One guarded step of a flow: :func:`guard` without holding a handle back, and where
    that cannot mend the step, the whole step taken at half its length (on a curved mesh
    neighbours' traced steps diverge in proportion to their length), down to
    2^-``STEP_HALVINGS`` of it, where the guard may hold a handle.  ``located``: what the
    traced step (``back``) kept of the space's slide (:func:`~meshslide.core.flow_step.flow_step`).
    Returns what :func:`guard` does."""
    test = FaceTest(reference, state, space.active, home)
    ones = np.ones(space.active.size)
    scale = 1.0
    for tries in range(STEP_HALVINGS + 1):
        if tries:
            scale *= 0.5
            located = {}
            back, new_state = flow_step(reference, state, space, targets * scale, dp * scale, ones, located=located)
        got = guard(reference, state, space, targets * scale, dp * scale, back, new_state, test,
                    hold_handles=tries == STEP_HALVINGS, located=located)
        if got is not None:
            return got
    raise AssertionError("the guard with hold_handles=True always returns a step")


def radial(reference, state, space, amount):
    """The fold-free gather (``amount`` > 0) or spread (< 0) of ``space`` (built on the
    state's positions) from ``state`` on ``reference``: the steps of
    ``DeformationSpace.displace_radial`` traced on the reference from where the vertices
    lie, guarded (:func:`guard`).  Returns the result relative to the reference (its
    base the state's positions) and the new state."""
    act = space.active
    targets, dp = space._radial_targets(amount)
    ones = np.ones(act.size)
    located = {}
    back, new_state = flow_step(reference, state, space, targets, dp, ones, located=located)
    test = FaceTest(reference, state, act, home_of(reference, state))
    back, new_state, dp, changed = guard(reference, state, space, targets, dp, back, new_state, test, located=located)
    P, face, coords = new_state
    res = SlideResult(P[act], act, face[act], coords[act], space.falloff, dp, back.status, back.walked, reference,
                      base=state[0], held=act[changed])
    return res, new_state
