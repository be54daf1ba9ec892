"""One step of the fold-free flow: each vertex's step traced on the input surface from
where it lies, and the orientations of the faces and corners the guard tests after it.
The flow (:mod:`~meshslide.core.flow`) takes the steps and the guard
(:mod:`~meshslide.core.guard`) mends them; both build on this module."""

from __future__ import annotations

import numpy as np

from .._jit import kernel, threads_for
from ..mesh import Mesh
from ..mesh.evaluate import face_weights
from .charts import CHARTS
from .limits import MAX_WALK_FACES
from .reproject import home_locations, state_after, take_back
from .result import SlideResult
from .status import STATUS_OK
from .trace import trace_steps

__all__ = ["flow_step", "edge_places", "face_corners", "turned_corners", "touched_faces", "home_of", "home_state", "TAKE_BACK_RINGS"]

# A step's landing points are taken back to the input surface searched one ring of faces
# round where their landing face's corners lie: a step moves a vertex by a fraction of
# its region, and two rings (what a whole stroke needs) would add much of a step's cost
# again (docs/algorithm.md, measurements behind the kernels).
TAKE_BACK_RINGS = 1


@kernel
def _fan_faces(vertex_offsets, vertex_corners, corner_face, verts, n_faces):
    """The faces round ``verts``, sorted, each once."""
    mark = np.zeros(n_faces, np.bool_)
    m = 0
    for v in verts:
        for k in range(vertex_offsets[v], vertex_offsets[v + 1]):
            f = corner_face[vertex_corners[k]]
            if not mark[f]:
                mark[f] = True
                m += 1
    out = np.empty(m, np.int64)
    j = 0
    for f in range(n_faces):
        if mark[f]:
            out[j] = f
            j += 1
    return out


@kernel
def _orientations(P, N, face_offsets, face_vertices, next_corner, prev_corner, vface, vcoords, faces, max_face):
    """Each face's vector area (Newell) against the sum of the surface's normals where its
    corners lie (``N`` interpolated at ``(vface, vcoords)``), (F,), and each of its corner
    triangles against that sum, (C,) in the faces' corner order."""
    F = faces.size
    C = 0
    for j in range(F):
        C += face_offsets[faces[j] + 1] - face_offsets[faces[j]]
    corner = np.empty(C)
    area = np.empty(F)
    w = np.empty(max_face)
    o = 0
    for j in range(F):
        f = faces[j]
        s = face_offsets[f]
        n = face_offsets[f + 1] - s
        nx = ny = nz = 0.0
        ax = ay = az = 0.0
        for c in range(s, s + n):
            v = face_vertices[c]
            g = vface[v]
            gs = face_offsets[g]
            gn = face_offsets[g + 1] - gs
            face_weights(gn, vcoords[v, 0], vcoords[v, 1], w)
            for k in range(gn):
                u = face_vertices[gs + k]
                nx += w[k] * N[u, 0]
                ny += w[k] * N[u, 1]
                nz += w[k] * N[u, 2]
            b = face_vertices[next_corner[c]]
            ax += 0.5 * (P[v, 1] * P[b, 2] - P[v, 2] * P[b, 1])
            ay += 0.5 * (P[v, 2] * P[b, 0] - P[v, 0] * P[b, 2])
            az += 0.5 * (P[v, 0] * P[b, 1] - P[v, 1] * P[b, 0])
        area[j] = ax * nx + ay * ny + az * nz
        for c in range(s, s + n):
            v = face_vertices[c]
            b = face_vertices[next_corner[c]]
            a = face_vertices[prev_corner[c]]
            ex, ey, ez = P[b, 0] - P[v, 0], P[b, 1] - P[v, 1], P[b, 2] - P[v, 2]
            fx, fy, fz = P[a, 0] - P[v, 0], P[a, 1] - P[v, 1], P[a, 2] - P[v, 2]
            corner[o] = (ey * fz - ez * fy) * nx + (ez * fx - ex * fz) * ny + (ex * fy - ey * fx) * nz
            o += 1
    return corner, area


def face_corners(reference: Mesh, faces: np.ndarray):
    """The corners of ``faces`` in order, (c,), and the index into ``faces`` of each."""
    t = reference.topology
    lo = t.face_offsets[faces]
    sizes = t.face_offsets[faces + 1] - lo
    owner = np.repeat(np.arange(faces.size), sizes)
    corners = np.repeat(lo, sizes) + (np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes))
    return corners, owner


def turned_corners(reference: Mesh, P: np.ndarray, face: np.ndarray, coords: np.ndarray, faces: np.ndarray):
    """The orientation of every corner triangle and of each of ``faces`` at positions ``P``.

    Returns ``(corner, face)``: (c,) the corners' ``(next - v) × (prev - v)`` against their
    face's normal, in the faces' corner order (:func:`face_corners`), and (F,) each face's
    vector area against that normal (``<= 0`` is a fold, as ``SlideResult.quality`` tests).
    The face's normal is the sum of the surface's normals where its corners lie: the
    reference's vertex normals interpolated at each vertex's ``(face, coords)``, continuous
    as a vertex crosses from face to face (a vertex at home has its own normal).  Each
    corner is taken against its face's normal, not its own: where the surface turns
    sharply within a face (Spot's horns: 77° between the corners' normals), a corner's
    own normal lies nearly in its corner triangle's plane, and a sound step of a vertex
    to the next face would read as a turn.
    """
    t = reference.topology
    return _orientations(P, reference.vertex_normals, t.face_offsets, t.face_vertices, t.next_corner, t.prev_corner,
                         face, coords, np.ascontiguousarray(faces, dtype=np.int64), int(t.max_face_size))


def touched_faces(reference: Mesh, vertices: np.ndarray) -> np.ndarray:
    t = reference.topology
    return _fan_faces(t.vertex_offsets, t.vertex_corners, t.corner_face, np.ascontiguousarray(vertices, np.int64),
                      t.face_offsets.size - 1)


def flow_step(reference, state, space, targets, dp, t, prev=None, redo=None, located=None):
    """One sub-step of the vertices of ``space`` by ``t`` (A,) of their displacements, on
    the reference: each traced from where it lies (:mod:`~meshslide.core.trace`), the boundary's vertices and any whose trace did not finish by
    the space's own slide taken back onto the reference (which moves them along their
    boundary, or stops or slides them as ``boundary=`` says).  Returns the step's result
    relative to the reference and the new state; a vertex with ``t == 0`` keeps its place
    exactly.  Given ``prev`` (a result of this step) and ``redo`` (local ids whose ``t``
    changed since), only those vertices are traced again: the guard's rounds change a few.
    ``located``: a dict that keeps, for these ``targets``, the places of the vertices the
    space's slide took back (:func:`edge_places`), so the guard's rounds do not slide the
    whole region again for a vertex whose part ``t`` it has already slid."""
    act = space.active
    P, home_f, home_c = state
    tp = reference.topology
    step = dp * t[:, None]
    idx = np.arange(act.size) if prev is None else np.asarray(redo, dtype=np.int64)
    ids = act[idx]
    with threads_for(idx.size, 1e-6, 1):
        f_i, c_i, s_i, w_i = trace_steps(
            reference.vertices, reference.vertex_normals, tp.arrays, tp.max_face_size,
            np.ascontiguousarray(home_f[ids]), np.ascontiguousarray(home_c[ids]),
            np.ascontiguousarray(space.normals[ids]), np.ascontiguousarray(step[idx]), 1, CHARTS[space.chart],
            MAX_WALK_FACES)
    edge = tp.boundary_vertex[ids] | (s_i != STATUS_OK)
    if edge.any():
        f_i[edge], c_i[edge], s_i[edge] = edge_places(reference, state, space, targets, t, step, idx[edge],
                                                      {} if located is None else located)
    still = t[idx] == 0.0
    f_i[still] = home_f[ids[still]]
    c_i[still] = home_c[ids[still]]
    m_i = reference.evaluate(f_i, c_i)
    m_i[still] = P[ids[still]]
    if prev is None:
        face, coords, status, crossed, moved = f_i, c_i, s_i, w_i, m_i
    else:
        face, coords = prev[0].face.copy(), prev[0].face_coords.copy()
        status, crossed, moved = prev[0].status.copy(), prev[0].walked.copy(), prev[0].moved.copy()
        face[idx], coords[idx], status[idx], crossed[idx], moved[idx] = f_i, c_i, s_i, w_i, m_i
    res = SlideResult(moved, act, face, coords, space.falloff, step, status, crossed, reference, base=P)
    return res, state_after(state, act, moved, face, coords)


def edge_places(reference, state, space, targets, t, step, e, located):
    """The places on the reference of the vertices ``e`` (local ids) by the space's own
    slide of ``t`` of their ``targets``, taken back onto the reference: (face, coords,
    status).  Each vertex's place depends on its own target and part only, so the slide
    locates the vertices not yet found alone (the locate of a whole region, for the dozen
    boundary vertices a step has, was most of a brush frame), and ``located`` ({part: (known, face, coords, status)}, each
    (A,)) keeps the places of every part slid for these targets, and a vertex found there
    is not slid again."""
    act = space.active
    te = t[e]
    face = np.zeros(e.size, np.int64)
    coords = np.zeros((e.size, 2))
    status = np.zeros(e.size, np.int8)
    need = np.ones(e.size, bool)
    for part, (known, kf, kc, ks) in located.items():
        hit = need & (te == part) & known[e]
        face[hit], coords[hit], status[hit] = kf[e[hit]], kc[e[hit]], ks[e[hit]]
        need &= ~hit
    if need.any():
        m = e[need]
        whole = space._locate(np.ascontiguousarray(targets * t[:, None]), step, rows=m)
        # Only those vertices are taken back (the search a vertex is most of a step's cost).
        sub = SlideResult(whole.moved[m], act[m], whole.face[m], whole.face_coords[m], whole.falloff[m],
                          whole.displacement[m], whole.status[m], whole.walked[m], whole.mesh)
        back, _ = take_back(reference, state, sub, TAKE_BACK_RINGS)
        face[need], coords[need], status[need] = back.face, back.face_coords, back.status
        for part in np.unique(te[need]):
            if part not in located:
                located[part] = (np.zeros(act.size, bool), np.zeros(act.size, np.int64), np.zeros((act.size, 2)),
                                 np.zeros(act.size, np.int8))
            known, kf, kc, ks = located[part]
            w = te[need] == part
            known[m[w]], kf[m[w]], kc[m[w]], ks[m[w]] = True, back.face[w], back.face_coords[w], back.status[w]
    return face, coords, status


def home_of(reference: Mesh, state):
    """Where each vertex's own corner is on the reference (the input's normals at rest): the
    state's places when its vertices are at home, as for a slide of the input."""
    return (state[1], state[2]) if state[0] is reference.vertices else home_locations(reference)


def home_state(mesh: Mesh):
    """The state of a mesh whose vertices are where they are: positions and home places."""
    face, coords = home_locations(mesh)
    return mesh.vertices, face, coords
