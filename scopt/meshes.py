"""Convex collision pieces of a URDF link's mesh: its hull, or a decomposition, cached on disk.

FCL gives penetration depths only for convex bodies, so every collision mesh becomes convex
pieces. A mesh whose convex hull sticks out of it by at most `MAX_PROTRUSION` (1 mm) becomes its
hull. Any other mesh is decomposed (on by default; SCOPT_MESH_DECOMPOSITION=off keeps the hulls):
CoACD (seeded, concavity threshold in m, at most 8 pieces, on a decimated copy of a large mesh)
gives the cuts; each piece is rebuilt from the real mesh's surface inside it and trimmed with
planes until no point of it lies more than 1 mm outside the real mesh, the rule of the shipped
Panda's link6 (`tools/convert_panda.py`). The rule is measured with exact signed distances
(libigl: AABB tree, generalised winding number) at the piece's vertices, along its edges every
0.5 mm and on its faces about every 2 mm² (on a closed mesh coarse to fine: a measured point
settles its neighbours, exactly inside its surface-free ball or by the 1-Lipschitz bound, see
`Original.protrusion`); a piece that still breaks it after a second round of cuts is dropped,
and a decomposition that provably leaves more than `MAX_UNCOVERED` uncovered is given up. Pieces with more than `MAX_PIECE_VERTICES` vertices become the hull of a subset
of their vertices (inside the piece, so never further out). What the pieces leave uncovered
(mesh surface outside every piece, where a shallow contact can be missed) is measured and
reported (`MeshConversion.describe`, `scopt inspect`).

Conversions are cached in `cache_dir()` keyed by the mesh file's content, the scale and the
parameters here, so a second load reads a small file instead of converting again. All
lengths are in m.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import HalfspaceIntersection, cKDTree

_LOG = logging.getLogger(__name__)

#: m: no piece may lie further than this outside the real mesh (and the hull is kept within it)
MAX_PROTRUSION = 1e-3
#: most vertices of one convex piece (more cost time in every FCL query)
MAX_PIECE_VERTICES = 200
#: m: a decomposition that leaves more of the real surface than this outside every piece is not
#: used, the hull is kept: the validation certifies against the model, and a real surface
#: this far outside it could touch an obstacle that the check never sees (the default
#: safety margin is 1 cm); the hull errs only on the side of false collisions
MAX_UNCOVERED = 0.01
#: CoACD settings of the automatic decomposition, seeded. `real_metric`: the concavity `threshold`
#: is in m (the trimming to MAX_PROTRUSION removes what is left of it, so a coarse threshold
#: trades coverage for speed and few pieces); `max_convex_hull`: at most that many pieces per mesh
#: (CoACD merges the closest ones); small `resolution` and MCTS settings keep CoACD to seconds.
COACD_SETTINGS = {"threshold": 0.01, "real_metric": True, "max_convex_hull": 8, "preprocess_mode": "auto",
                  "preprocess_resolution": 30, "resolution": 500, "mcts_nodes": 5, "mcts_iterations": 20,
                  "mcts_max_depth": 1, "pca": False, "merge": True, "seed": 0}
#: meshes with more triangles are decimated to about this many before CoACD (its run time grows with them)
MAX_DECOMPOSITION_FACES = 3000
#: bump when the conversion changes: older cache entries are then not read
CACHE_VERSION = 4
N_SAMPLES = 4000  # surface samples per piece in the last round of cuts
FINAL_SAMPLES = 20000  # most surface samples of the final protrusion check of one piece
EDGE_STEP = 0.5e-3  # m: spacing of the points checked along a piece's edges
BOUND_BELOW = 0.8e-3  # m: the final check settles a point by a 1-Lipschitz bound from a measured neighbour below this
SIGN_WITHIN = 0.5e-3  # m: nearer the surface a point's protrusion is taken as its distance (an upper bound)


# --------------------------------------------------------------------------- geometry


def _closest_on_triangles(p, a, b, c):
    """Closest points (K, 3) on triangles (a, b, c) (K, 3 each) to points p (K, 3) (Ericson,
    Real-Time Collision Detection 5.1.5, vectorised over the K pairs)."""
    ab, ac, bc = b - a, c - a, c - b
    ap, bp, cp = p - a, p - b, p - c
    d1 = (ab * ap).sum(-1)
    d2 = (ac * ap).sum(-1)
    d3 = (ab * bp).sum(-1)
    d4 = (ac * bp).sum(-1)
    d5 = (ab * cp).sum(-1)
    d6 = (ac * cp).sum(-1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    den = va + vb + vc
    den = np.where(np.abs(den) < 1e-300, 1e-300, den)
    best = a + ab * (vb / den)[..., None] + ac * (vc / den)[..., None]
    for mask, q in (
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), lambda: b + bc * (
                (d4 - d3) / np.where((d4 - d3) + (d5 - d6) == 0, 1, (d4 - d3) + (d5 - d6)))[..., None]),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), lambda: a + ac * (d2 / np.where(d2 - d6 == 0, 1, d2 - d6))[..., None]),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), lambda: a + ab * (d1 / np.where(d1 - d3 == 0, 1, d1 - d3))[..., None]),
            ((d6 >= 0) & (d5 <= d6), lambda: c),
            ((d3 >= 0) & (d4 <= d3), lambda: b),
            ((d1 <= 0) & (d2 <= 0), lambda: a)):
        best = np.where(mask[..., None], q(), best)
    return best


def point_triangle_distance(points, tris, return_closest=False, block=2000, max_pairs=1_000_000):
    """Unsigned distance (N,) from points (N, 3) to the triangle set tris (F, 3, 3), m; with
    `return_closest` also the closest surface points (N, 3).

    Exact. Only the triangles that can be nearest are evaluated: those whose bounding sphere
    (around the centroid) comes within the distance to the nearest vertex, an upper bound.
    (A numpy reference; the conversion itself uses libigl's AABB tree, `Original`.)
    """
    points = np.asarray(points, float).reshape(-1, 3)
    tris = np.asarray(tris, float).reshape(-1, 3, 3)
    dist = np.full(len(points), np.inf)
    closest = np.zeros((len(points), 3))
    if not len(points) or not len(tris):
        return (dist, closest) if return_closest else dist
    centroid = tris.mean(1)
    radius = np.linalg.norm(tris - centroid[:, None], axis=-1).max(1)
    upper = cKDTree(tris.reshape(-1, 3)).query(points)[0]
    centres = cKDTree(centroid)
    for s in range(0, len(points), block):
        idx = np.arange(s, min(s + block, len(points)))
        lists = centres.query_ball_point(points[idx], upper[idx] + radius.max() + 1e-12)
        pi = np.repeat(idx, [len(x) for x in lists])
        ti = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
        keep = np.linalg.norm(points[pi] - centroid[ti], axis=1) - radius[ti] <= upper[pi] + 1e-12
        pi, ti = pi[keep], ti[keep]
        for k in range(0, len(pi), max_pairs):
            P, T = pi[k:k + max_pairs], ti[k:k + max_pairs]
            q = _closest_on_triangles(points[P], tris[T, 0], tris[T, 1], tris[T, 2])
            d = np.linalg.norm(points[P] - q, axis=1)
            order = np.lexsort((d, P))
            first = order[np.r_[True, P[order][1:] != P[order][:-1]]]
            better = d[first] < dist[P[first]]
            dist[P[first][better]] = d[first][better]
            closest[P[first][better]] = q[first][better]
    return (dist, closest) if return_closest else dist


class Original:
    """The original collision mesh: signed distance to its surface (negative inside), m.

    libigl's AABB tree gives the exact distance to the nearest triangle, its fast winding number
    the side (inside where the generalised winding number is >= 1/2), which also classifies the
    open triangle soups that many URDF meshes are (.dae exports with cracks). Both hierarchies are
    built once per mesh. `closed`: the mesh, with coincident vertices merged, is watertight and
    consistently oriented, so its winding number is an integer off the surface and the side is
    constant on every ball that the surface does not cross (`protrusion` uses that)."""

    def __init__(self, mesh):
        import igl

        self.mesh = mesh
        self.tris = mesh.triangles
        self.vertices = np.ascontiguousarray(mesh.vertices, dtype=float)
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self.watertight = bool(mesh.is_watertight and mesh.is_winding_consistent)
        merged = trimesh.Trimesh(self.vertices, self.faces, process=False)
        merged.merge_vertices(merge_tex=True, merge_norm=True)
        self.closed = bool(merged.is_watertight and merged.is_winding_consistent)
        self._tree = igl.AABB()
        self._tree.init(self.vertices, self.faces)
        self._winding = igl.FastWindingNumberBVH()
        self._winding.init(self.vertices, self.faces, 2)

    def distance(self, points) -> tuple:
        """(unsigned distance (N,), closest surface points (N, 3)) of points (N, 3) to the surface, m (exact)."""
        points = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
        if not len(points):
            return np.zeros(0), np.zeros((0, 3))
        sq, _, closest = self._tree.squared_distance(self.vertices, self.faces, points)
        return np.sqrt(np.maximum(sq, 0.0)), np.asarray(closest, float)

    def is_inside(self, points) -> np.ndarray:
        """Which points (N, 3) have a generalised winding number >= 1/2 (libigl's fast winding number)."""
        points = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
        if not len(points):
            return np.zeros(0, bool)
        return np.asarray(self._winding.winding_number(points, 2.0)) >= 0.5

    def signed_distance(self, points, exact_within: float = 0.0) -> tuple:
        """(signed distance (N,), closest surface points (N, 3)) of points (N, 3), m.

        The distance is exact (libigl's AABB tree); the side is the generalised winding number
        (libigl's fast winding number), right for overlapping shells and cracked exports alike,
        where the nearest triangle's normal is not. Points nearer the surface than
        `exact_within` keep a positive sign (their distance is an upper bound of their protrusion
        either way), which spares their winding numbers."""
        d, closest = self.distance(points)
        sign = np.ones(len(d))
        todo = np.flatnonzero(d > exact_within)
        if len(todo):
            sign[todo] = np.where(self.is_inside(np.asarray(points, float).reshape(-1, 3)[todo]), -1.0, 1.0)
        return sign * d, closest

    def inside(self, points):
        return self.signed_distance(points)[0] < 0

    def protrusion(self, points, return_closest=False, exact_within: float = SIGN_WITHIN,
                   bound_below: float = 0.0):
        """Protrusion of each point (N, 3): its distance to the original surface if not inside it,
        else 0 (m), or an upper bound of it. Points nearer the surface than `exact_within` get their
        distance (an upper bound); with `return_closest` also the nearest surface point of each
        point found protruding (N, 3) (the point itself for the others).

        On a closed mesh the points are measured coarse to fine (every 16th, every 4th, the rest),
        and a measured point c settles the points near it: one inside at depth D proves every point
        within D of it inside (the surface does not cross that ball: protrusion 0, exact); one outside
        at distance D proves the side of the points within D (no winding number needed); and, the
        protrusion being 1-Lipschitz, a point x with protrusion(c) + |x - c| <= `bound_below` gets
        that sum, an upper bound (no query; x is then at most `bound_below` out). With
        `bound_below` 0 the figures are those of measuring every point."""
        points = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
        if not self.closed or len(points) < 64:
            s, closest = self.signed_distance(points, exact_within=exact_within)
            d = np.maximum(s, 0.0)
            q = np.where((s > 0)[:, None], closest, points)
            return (d, q) if return_closest else d
        order = _morton_order(points)  # neighbours in this order are (mostly) neighbours in space
        points = points[order]
        d, q = np.zeros(len(points)), points.copy()
        side = np.zeros(len(points), np.int8)  # 0 not known, 1 outside, -1 inside
        pending = np.ones(len(points), bool)
        measured = np.zeros(len(points), bool)
        depth = np.zeros(len(points))  # radius of the surface-free ball of a measured point
        for stride in (16, 4, 1):
            idx = np.flatnonzero(pending)[::stride]
            if not len(idx):
                break
            dist, closest = self.distance(points[idx])
            ask = (dist > exact_within) & (side[idx] == 0)
            inside = side[idx] == -1
            inside[ask] = self.is_inside(points[idx[ask]])
            pending[idx], measured[idx] = False, True
            out = ~inside
            d[idx[out]], q[idx[out]] = dist[out], closest[out]
            depth[idx] = np.where(inside | (dist > exact_within), dist, 0.0)
            rest = np.flatnonzero(pending)
            if stride == 1 or not len(rest):
                break
            centres = np.flatnonzero(measured)
            at = np.searchsorted(centres, rest)  # the measured points just before and after in the order
            for c in (centres[np.maximum(at - 1, 0)], centres[np.minimum(at, len(centres) - 1)]):
                open_ = pending[rest]
                x, c = rest[open_], c[open_]
                gap = np.linalg.norm(points[x] - points[c], axis=1)
                free = (gap < depth[c] * (1 - 1e-9)) & (side[x] == 0)  # x lies in c's surface-free ball
                side[x[free]] = np.where(d[c[free]] > 0, 1, -1)
                bound = d[c] + gap  # protrusion is 1-Lipschitz
                by_bound = (bound <= bound_below) & (side[x] != -1)
                d[x[by_bound]] = bound[by_bound]
                pending[x[(side[x] == -1) | by_bound]] = False
        d[order], q[order] = d.copy(), q.copy()
        return (d, q) if return_closest else d


def _morton_order(points: np.ndarray) -> np.ndarray:
    """Indices that put points (N, 3) in Morton (Z-curve) order on a 2**10 grid over their bounds."""
    lo, hi = points.min(0), points.max(0)
    cell = np.clip(((points - lo) / np.maximum(hi - lo, 1e-12) * 1023).astype(np.int64), 0, 1023)
    code = np.zeros(len(points), np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cell[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")


def hull_mesh(points) -> trimesh.Trimesh:
    """The convex hull of points (P, 3) as a closed trimesh with outward faces (scipy's qhull,
    oriented by its facet normals; no repair pass)."""
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, float)
    ch = ConvexHull(pts)
    used, faces = np.unique(ch.simplices, return_inverse=True)
    faces = faces.reshape(-1, 3)
    vertices = pts[used]
    t = vertices[faces]
    flip = (np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) * ch.equations[:, :3]).sum(1) < 0
    faces[flip] = faces[flip][:, ::-1]
    return trimesh.Trimesh(vertices, faces, process=False)


def planes_of(h):
    """(A (F, 3), b (F,)): the piece h as {x : A x <= b}, one row per non-degenerate face."""
    A = np.asarray(h.face_normals, float).copy()
    keep = np.linalg.norm(A, axis=1) > 0.5
    return A[keep], (A * h.triangles[:, 0]).sum(1)[keep]


def contains(h, points, tol=1e-7, first=32, chunk=2048):
    """Which points (N, 3) lie in the convex hull h (a trimesh), within tol (m). The planes of the
    `first` largest faces reject most outside points; the rest are tested against every plane,
    `chunk` points at a time."""
    A, b = planes_of(h)
    area = np.asarray(h.area_faces)[np.linalg.norm(h.face_normals, axis=1) > 0.5]
    order = np.argsort(-area)
    A, b = A[order], b[order]
    points = np.asarray(points, float)
    lo, hi = h.bounds
    alive = np.flatnonzero(((points >= lo - tol) & (points <= hi + tol)).all(1))
    alive = alive[(points[alive] @ A[:first].T - b[:first] <= tol).all(1)]
    out = np.zeros(len(points), bool)
    for s in range(0, len(alive), chunk):
        i = alive[s:s + chunk]
        out[i] = (points[i] @ A[first:].T - b[first:]).max(1, initial=-np.inf) <= tol
    return out


def convex_from_halfspaces(A, b):
    """Convex polytope {x : A x <= b} as a trimesh, None if (nearly) empty."""
    from scipy.optimize import linprog  # here: scipy.optimize is half of `import scopt`
    from scipy.spatial import QhullError

    norm = np.linalg.norm(A, axis=1)
    res = linprog(np.r_[np.zeros(3), -1.0], A_ub=np.c_[A, norm], b_ub=b,
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if res.status != 0 or res.x[3] < 1e-5:
        return None
    try:
        hs = HalfspaceIntersection(np.c_[A, -b], res.x[:3])
    except QhullError:  # nearly degenerate input (coplanar faces repeat): dedupe, then joggle
        H = np.unique(np.round(np.c_[A / norm[:, None], -b / norm], 12), axis=0)
        hs = HalfspaceIntersection(H, res.x[:3], qhull_options="QJ")
    try:
        return hull_mesh(hs.intersections)
    except QhullError:  # flat: no volume left
        return None


def distance_to_union(points, pieces):
    """Distance (m) from each point (N, 3) to the union of convex pieces (trimesh hulls; 0 inside one)."""
    import igl

    points = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
    d = np.zeros(len(points))
    out = ~np.any([contains(h, points) for h in pieces], axis=0)
    if out.any():
        d[out] = np.sqrt(np.min([igl.point_mesh_squared_distance(
            points[out], np.ascontiguousarray(h.vertices, dtype=float), np.ascontiguousarray(h.faces, dtype=np.int64))[0]
            for h in pieces], axis=0))
    return d


def sample_piece(h, n, seed, edge_step: float | None = None):
    """(points, normals) on the convex piece h: n seeded surface samples, its vertices and, with
    `edge_step` (m), points along every edge at that spacing (where a cut piece sticks out most)."""
    pts, fid = trimesh.sample.sample_surface(h, n, seed=seed)
    points, normals = [pts, h.vertices], [h.face_normals[fid], h.vertex_normals]
    if edge_step:
        edges, faces = h.face_adjacency_edges, h.face_adjacency
        a, b = h.vertices[edges[:, 0]], h.vertices[edges[:, 1]]
        steps = np.clip(np.ceil(np.linalg.norm(b - a, axis=1) / edge_step), 1, 400).astype(int)
        inner = steps - 1  # the ends are vertices, sampled already
        t = np.concatenate([np.arange(1, k) / k for k in steps])
        points.append(np.repeat(a, inner, 0) + t[:, None] * np.repeat(b - a, inner, 0))
        nrm = h.face_normals[faces[:, 0]] + h.face_normals[faces[:, 1]]
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        normals.append(np.repeat(nrm, inner, 0))
    return np.vstack(points), np.vstack(normals)


# --------------------------------------------------------------------------
# link6 decomposition
# --------------------------------------------------------------------------

def cut_protrusions(h, witnesses, orig, target=0.8e-3, limit=0.95e-3, soft_depth=1.5e-3,
                    n=4000, n_final=N_SAMPLES, iters=60):
    """Cut protruding caps off the convex piece h (see module docstring, step 3).

    witnesses: original-surface points inside h; a cut's "depth" is how far it
    reaches into them.  Samples protruding by at most `limit` are only cut if a
    cut no deeper than `soft_depth` exists.
    """
    A, b = planes_of(h)
    cut = []
    w = witnesses[contains(h, witnesses)]  # kept to those inside h, cut by cut
    for it in range(iters):
        s, sn = sample_piece(h, n, seed=it, edge_step=2 * EDGE_STEP)
        d, q = orig.protrusion(s, return_closest=True, exact_within=0.75 * target, bound_below=target)
        done = d.max() <= target or (it > 0 and not cut and d.max() <= limit)
        if done:
            if n >= n_final:
                break
            n = n_final
            continue
        alive = np.ones(len(s), bool)
        cut, off = [], []
        for i in np.argsort(-d):
            if d[i] <= target:
                break
            if not alive[i]:
                continue
            u = (s[i] - q[i]) / d[i]
            best = None
            for nrm in (u, sn[i], u + sn[i]):
                nrm = nrm / np.linalg.norm(nrm)
                o = min(nrm @ q[i] + 0.4e-3, nrm @ s[i] - (d[i] - 0.4e-3))
                depth = max((w @ nrm - o).max(initial=0.0), 0.0)
                if best is None or depth < best[0]:
                    best = (depth, nrm, o)
            depth, nrm, o = best
            if d[i] <= limit and depth > soft_depth:
                alive[i] = False
                continue
            cut.append(nrm)
            off.append(o)
            alive &= s @ nrm <= o
            if len(cut) >= 10:
                break
        if not cut:
            continue
        h2 = convex_from_halfspaces(np.vstack([A, cut]), np.r_[b, off])
        if h2 is None:
            return None
        h = h2
        w = w[(w @ np.asarray(cut).T <= np.asarray(off) + 1e-7).all(1)]
        A, b = planes_of(h)
    return h


def bounded_hull(points: np.ndarray, max_vertices: int = MAX_PIECE_VERTICES) -> np.ndarray:
    """Vertices (V, 3), V <= max_vertices, of a hull inside the hull of `points` (P, 3).

    Greedy: start from the extreme points along the axes, then add the points farthest
    outside the current hull until the budget is spent. The result never sticks out of the
    original hull; what it leaves out is measured by the caller (`distance_to_union`).
    """
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, float)
    verts = pts[ConvexHull(pts).vertices]
    if len(verts) <= max_vertices:
        return verts
    chosen = list(dict.fromkeys(int(i) for i in np.r_[verts.argmin(0), verts.argmax(0)]))
    centre = verts.mean(0)
    chosen += [int(i) for i in np.argsort(-np.linalg.norm(verts - centre, axis=1)) if i not in chosen][:4]
    while len(chosen) < max_vertices:
        eq = ConvexHull(verts[chosen]).equations  # outward normal, offset: n.x + d <= 0 inside
        heights = verts @ eq[:, :3].T + eq[:, 3]
        facet, height = heights.argmax(1), heights.max(1)
        height[chosen] = -np.inf
        # the farthest point of each facet (as quickhull adds them), the farthest of those first
        order = np.lexsort((-height, facet))
        winners = order[np.r_[True, facet[order][1:] != facet[order][:-1]]]
        winners = winners[np.argsort(-height[winners])]
        fresh = [int(i) for i in winners[:min(16, max_vertices - len(chosen))] if height[i] > 1e-7]
        if not fresh:
            break
        chosen += fresh
    return verts[chosen]


def piece_protrusion(orig: Original, piece, seed: int = 0) -> float:
    """How far (m) the convex piece (a trimesh hull) gets outside the original mesh: the largest
    protrusion over its vertices, points along its edges every EDGE_STEP and surface samples about
    one per 2 mm² (at least 2000, at most FINAL_SAMPLES)."""
    n = int(np.clip(piece.area / 2e-6, 2000, FINAL_SAMPLES))
    return float(orig.protrusion(sample_piece(piece, n, seed, edge_step=EDGE_STEP)[0], bound_below=BOUND_BELOW).max())


def coacd_input(mesh, max_faces: int = MAX_DECOMPOSITION_FACES):
    """The mesh CoACD decomposes: `mesh` itself, or with more than `max_faces` triangles a quadric
    decimation to about that many (fast-simplification, through trimesh). Only the cut planes come
    from it: the pieces are rebuilt from, trimmed against and measured on the original mesh."""
    if len(mesh.faces) <= max_faces:
        return mesh
    try:
        small = mesh.simplify_quadric_decimation(face_count=max_faces)
    except (ImportError, ValueError):
        return mesh
    return small if len(small.faces) and small.volume > 0 else mesh


def _within_budget(piece):
    """The piece (a trimesh hull, or None) cut down to MAX_PIECE_VERTICES vertices (`bounded_hull`),
    before its final check, so that the piece measured is the piece used."""
    if piece is None or len(piece.vertices) <= MAX_PIECE_VERTICES:
        return piece
    return hull_mesh(bounded_hull(piece.vertices))


class Uncovered(Exception):
    """Raised by `decompose` when the pieces will leave more of the mesh uncovered than asked:
    `gap` (m) is a lower bound of the largest distance of a mesh vertex outside every piece."""

    def __init__(self, gap: float):
        super().__init__(f"at least {gap * 1e3:.1f} mm of the mesh left uncovered")
        self.gap = gap


def decompose(mesh, orig: Original, settings: dict = COACD_SETTINGS, surface_samples: int = 30000,
              final_samples: int = N_SAMPLES, cut_samples: int = 2000, log=lambda *a: None,
              give_up_beyond: float | None = None) -> list:
    """Convex pieces (trimesh.Trimesh) of `mesh`, none sticking out of it by more than MAX_PROTRUSION.

    1. CoACD (seeded `settings`) on `coacd_input(mesh)`; 2. each piece replaced by the hull of the
    original surface (samples and vertices) inside it, which removes CoACD's inflation; 3. remaining
    protrusions cut off with planes (`cut_protrusions`); 4. each piece measured (`piece_protrusion`): one more
    round of cuts with a lower target when it sticks out more than MAX_PROTRUSION, dropped if it
    still does; pieces that others cover are dropped.

    With `give_up_beyond` (m), raises `Uncovered` as soon as a mesh vertex that trimming left
    outside its piece is further than that from the pieces trimmed so far and from the untrimmed
    hulls of the rest: every final piece lies inside one of those, so the final under-coverage
    (`_coverage`, which measures the vertices too) would be at least as large.
    """
    import coacd

    coacd.set_log_level("error")
    t0 = time.perf_counter()
    work = coacd_input(mesh)
    parts = coacd.run_coacd(coacd.Mesh(work.vertices, work.faces), **settings)
    log(f"  coacd: {len(parts)} pieces in {time.perf_counter() - t0:.1f} s ({len(work.faces)} faces)")
    vertices = np.asarray(mesh.vertices, float)
    surf = np.vstack([trimesh.sample.sample_surface(mesh, surface_samples, seed=0)[0], vertices])
    pieces, envelope = [], {}  # envelope: piece index -> a hull that holds whatever becomes of it
    work_items = []
    for k, (v, _) in enumerate(parts):
        c = hull_mesh(np.asarray(v))
        inside = contains(c, surf, tol=1e-6)
        w = surf[inside]
        if len(w) < 4 or np.linalg.matrix_rank(w - w.mean(0), tol=1e-6) < 3:  # no volume
            continue
        work_items.append((k, c, w, vertices[inside[len(surf) - len(vertices):]]))  # surf ends with them
        envelope[k] = hull_mesh(w)
    for k, c, w, corners in work_items:
        h = envelope[k]  # step 2: hull of the original surface inside the piece
        t1 = time.perf_counter()
        h = _within_budget(cut_protrusions(h, w, orig, n=cut_samples, n_final=final_samples))
        if h is not None:
            h.metadata["protrusion"] = piece_protrusion(orig, h, seed=1000 + k)
            if h.metadata["protrusion"] > MAX_PROTRUSION:  # the samples of the cuts missed a spot
                h = _within_budget(cut_protrusions(h, w, orig, target=0.5e-3, limit=0.7e-3, n=final_samples,
                                                   n_final=final_samples))
                if h is not None:
                    h.metadata["protrusion"] = piece_protrusion(orig, h, seed=2000 + k)
                    if h.metadata["protrusion"] > MAX_PROTRUSION:
                        h = None
        if h is None:
            log(f"  piece {k}: dropped (could not be trimmed to {MAX_PROTRUSION * 1e3:g} mm)")
            del envelope[k]
        else:
            envelope[k] = h
        if give_up_beyond is not None:
            lost = corners if h is None else corners[~contains(h, corners)]
            if len(lost) and envelope:
                gap = float(distance_to_union(lost, list(envelope.values())).max())
                if gap > give_up_beyond:
                    log(f"  piece {k}: leaves at least {gap * 1e3:.1f} mm uncovered: given up")
                    raise Uncovered(gap)
        if h is None:
            continue
        log(f"  piece {k}: coacd {len(c.vertices)} verts {c.volume * 1e6:.1f} cm3 -> "
            f"{len(h.vertices)} verts {h.volume * 1e6:.1f} cm3 in {time.perf_counter() - t1:.1f} s")
        pieces.append(h)
    # drop pieces whose share of the original surface is covered by the others
    for k in range(len(pieces) - 1, -1, -1):
        others = pieces[:k] + pieces[k + 1:]
        mine = surf[contains(pieces[k], surf)]
        mine = mine[::max(1, len(mine) // 3000)]  # a subsample decides
        probe = mine[::max(1, len(mine) // 100)]  # a part of it that is uncovered ends the test early
        if not len(mine) or not others or distance_to_union(probe, others).max() >= 0.2e-3:
            continue
        if distance_to_union(mine, others).max() < 0.2e-3:
            log(f"  dropping redundant piece {k}")
            pieces = others
    pieces.sort(key=lambda h: -h.volume)  # largest first, for a stable order
    return pieces


# --------------------------------------------------------------------------- conversion and cache


@dataclass(frozen=True)
class MeshConversion:
    """How one collision mesh became convex pieces (lengths in m).

    method: "hull" (the convex hull, within MAX_PROTRUSION of the mesh) or "decomposition";
    pieces: vertex arrays (V, 3) in the mesh's frame, scaled; hull_protrusion: how far the
    mesh's own convex hull lies outside the mesh; protrusion: the same for the pieces (the
    largest over surface samples); coverage_gap / coverage_p99: the largest / 99th percentile
    distance of mesh surface samples and vertices outside every piece (0 when covered);
    seconds: time the conversion took when it was computed; cached: read from the cache.
    """

    source: str
    method: str
    pieces: tuple
    mesh_vertices: int
    hull_vertices: int
    hull_protrusion: float
    protrusion: float
    coverage_gap: float
    coverage_p99: float
    seconds: float
    cached: bool = False

    @property
    def simplified(self) -> bool:
        """True when the pieces have fewer vertices than the mesh's hull (a vertex budget applied)."""
        return self.method == "hull" and len(self.pieces[0]) < self.hull_vertices

    def describe(self) -> str:
        """One line: what was done, how far outside the mesh, how much of it is left uncovered (mm)."""
        name = Path(self.source).name
        if self.method == "decomposition":
            what = (f"{name}: {len(self.pieces)} convex pieces ({sum(len(p) for p in self.pieces)} vertices; its "
                    f"hull stuck out {self.hull_protrusion * 1e3:.1f} mm)")
        elif self.simplified:
            what = f"{name}: hull simplified from {self.hull_vertices} to {len(self.pieces[0])} vertices"
        else:
            what = f"{name}: convex hull ({len(self.pieces[0])} vertices)"
        return (f"{what}; at most {self.protrusion * 1e3:.2f} mm outside the mesh; uncovered: max "
                f"{self.coverage_gap * 1e3:.2f} mm, p99 {self.coverage_p99 * 1e3:.2f} mm")


def cache_dir() -> Path:
    """Folder of the conversion cache: $SCOPT_CACHE_DIR, else $XDG_CACHE_HOME/scopt, else ~/.cache/scopt."""
    if os.environ.get("SCOPT_CACHE_DIR"):
        return Path(os.environ["SCOPT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "scopt"


def decomposition_enabled() -> bool:
    """False when the environment variable SCOPT_MESH_DECOMPOSITION is 0, off, no or false (on by default)."""
    return os.environ.get("SCOPT_MESH_DECOMPOSITION", "on").strip().lower() not in ("0", "off", "no", "false")


def _cache_key(content: bytes, scale) -> str:
    params = {"version": CACHE_VERSION, "scale": [round(float(s), 12) for s in scale],
              "decompose": decomposition_enabled(),
              "max_protrusion": MAX_PROTRUSION, "max_piece_vertices": MAX_PIECE_VERTICES, "coacd": COACD_SETTINGS,
              "max_decomposition_faces": MAX_DECOMPOSITION_FACES}
    h = hashlib.sha256(content)
    h.update(json.dumps(params, sort_keys=True).encode())
    return h.hexdigest()


def _read_cache(path: Path) -> MeshConversion | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            info = json.loads(str(data["info"]))
            pieces = tuple(np.asarray(data[f"piece{k}"], float) for k in range(int(info.pop("count"))))
    except (OSError, KeyError, ValueError):
        return None
    return MeshConversion(pieces=pieces, cached=True, **info)


def _write_cache(path: Path, conversion: MeshConversion) -> None:
    """Store `conversion` at `path` atomically; a cache that cannot be written is skipped."""
    info = {k: v for k, v in asdict(conversion).items() if k not in ("pieces", "cached")}
    info["count"] = len(conversion.pieces)
    arrays = {f"piece{k}": p for k, p in enumerate(conversion.pieces)}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, info=np.array(json.dumps(info)), **arrays)
        os.replace(tmp, path)
    except OSError:
        pass


def convex_pieces(path: str | Path, scale=(1.0, 1.0, 1.0), log=lambda *a: None) -> MeshConversion:
    """The convex pieces of the mesh file at `path` (scaled), through the on-disk cache.

    The hull when it lies within MAX_PROTRUSION of the mesh, else a CoACD decomposition
    trimmed to that rule; every piece at most MAX_PIECE_VERTICES vertices. Raises SceneError
    naming the file when it cannot be read.
    """
    from .geometry import read_mesh_file

    path = Path(path)
    entry = _entry(path, scale)
    if entry.is_file():
        found = _read_cache(entry)
        if found is not None:
            return found
    t0 = time.perf_counter()
    mesh = read_mesh_file(path, scale)
    if decomposition_enabled():
        _LOG.info("converting %s into convex pieces (once: the result is cached in %s)", path, cache_dir())
    conversion = _convert(mesh, str(path), log)
    conversion = MeshConversion(**{**asdict(conversion), "seconds": time.perf_counter() - t0})
    _write_cache(entry, conversion)
    return conversion


def _entry(path: Path, scale) -> Path:
    return cache_dir() / "meshes" / f"{_cache_key(path.read_bytes(), scale)}.npz"


def _convert_into_cache(item) -> None:
    """Worker of `prepare`: convert one (path, scale) into the cache; errors are left to the caller's
    own `convex_pieces`, which raises them with the URDF field."""
    try:
        convex_pieces(*item)
    except Exception:  # noqa: BLE001 - reported again, properly, by the sequential pass
        return


def prepare(items, workers: int | None = None) -> int:
    """Convert the meshes of `items` ((path, scale) pairs) that are not in the cache yet, over up to
    `workers` processes (default: one per CPU), so that the `convex_pieces` calls that follow read
    the cache. Each mesh's result is the same as converted alone (each is seeded on its own). Uses
    fork, so only where the platform has it (elsewhere, and for one mesh, nothing is done here).
    Returns the number of meshes converted."""
    import multiprocessing

    pending, seen = [], set()
    for path, scale in items:
        try:
            path = Path(path)
            key = _entry(path, scale)
        except OSError:
            continue
        if key not in seen and not key.is_file():
            seen.add(key)
            pending.append((path, tuple(float(s) for s in scale)))
    if pending and decomposition_enabled():
        _LOG.warning("converting %d collision mesh(es) into convex pieces, once (a minute or more for an arm; "
                     "cached in %s; SCOPT_MESH_DECOMPOSITION=off keeps convex hulls)", len(pending), cache_dir())
    workers = min(workers or os.cpu_count() or 1, len(pending))
    if workers < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return 0
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        list(pool.map(_convert_into_cache, pending))
    return len(pending)


def _hull_protrusion(orig: Original, hull) -> float:
    """How far (m) the mesh's hull sticks out of the mesh. The hull holds the mesh, so no point of
    its surface is inside it: the protrusion is the unsigned distance. 2000 samples decide when
    they find more than MAX_PROTRUSION (the figure is then a lower bound), else the full check."""
    n = 2000
    for edge_step in (None, EDGE_STEP):
        points = sample_piece(hull, n, seed=0, edge_step=edge_step)[0]
        found = float(orig.signed_distance(points, exact_within=np.inf)[0].max())
        if found > MAX_PROTRUSION:
            return found
        n = int(np.clip(hull.area / 2e-6, 2000, FINAL_SAMPLES))
    return found


def _coverage(mesh, pieces) -> tuple:
    """(max, 99th percentile) distance (m) of mesh surface samples and vertices outside every piece."""
    points = np.vstack([trimesh.sample.sample_surface(mesh, 20000, seed=3)[0], mesh.vertices])
    gap = distance_to_union(points, pieces)
    return float(gap.max()), float(np.percentile(gap, 99))


def _warn_uncovered(source: str, hull_protrusion: float, gap: float, log, at_least: bool = False) -> None:
    """Say that the mesh at `source` keeps its hull because a decomposition leaves `gap` (m; with
    `at_least`, a lower bound) of it uncovered, more than MAX_UNCOVERED."""
    amount = f"{'at least' if at_least else 'up to'} {gap * 1e3:.1f} mm"
    log(f"{source}: the decomposition leaves {amount} of the mesh uncovered (more than "
        f"{MAX_UNCOVERED * 1e3:g} mm): the hull is kept")
    _LOG.warning("%s: its convex hull sticks out %.1f mm, but a decomposition within %g mm of the mesh "
                 "leaves %s of it uncovered (more than %g mm): the hull is used, so states "
                 "near that link may be called collisions", source, hull_protrusion * 1e3,
                 MAX_PROTRUSION * 1e3, amount, MAX_UNCOVERED * 1e3)


def _convert(mesh, source: str, log) -> MeshConversion:
    from .geometry import ConvexMesh

    ConvexMesh.from_points(mesh.vertices)  # ModelError (a ValueError) when the mesh spans no volume
    hull = mesh.convex_hull
    orig = Original(mesh)
    hull_protrusion = _hull_protrusion(orig, hull) if len(mesh.faces) else 0.0
    method, pieces = "hull", [hull]
    if hull_protrusion > MAX_PROTRUSION and decomposition_enabled():
        try:
            import coacd  # noqa: F401
        except ImportError:
            log(f"{source}: the convex hull sticks out {hull_protrusion * 1e3:.1f} mm, but CoACD is missing "
                "(pip install coacd): the hull is used")
        else:
            try:
                found = decompose(mesh, orig, log=log, give_up_beyond=MAX_UNCOVERED)
            except Uncovered as exc:
                _warn_uncovered(source, hull_protrusion, exc.gap, log, at_least=True)
                found = []
            if found:
                method, pieces = "decomposition", found
    bounded = [hull_mesh(bounded_hull(p.vertices)) for p in pieces]
    protrusion = hull_protrusion
    if method == "decomposition":  # a piece cut to its vertex budget lies inside the measured piece
        protrusion = max(piece_protrusion(orig, b, seed=77 + k) if len(b.vertices) < len(p.vertices)
                         else p.metadata["protrusion"] for k, (p, b) in enumerate(zip(pieces, bounded)))
    gap, p99 = _coverage(mesh, bounded)
    if method == "decomposition" and gap > MAX_UNCOVERED:
        _warn_uncovered(source, hull_protrusion, gap, log)
        method, bounded, protrusion = "hull", [hull_mesh(bounded_hull(hull.vertices))], hull_protrusion
        gap, p99 = _coverage(mesh, bounded)
    return MeshConversion(source=source, method=method, pieces=tuple(np.asarray(p.vertices, float) for p in bounded),
                          mesh_vertices=len(mesh.vertices), hull_vertices=len(hull.vertices),
                          hull_protrusion=hull_protrusion, protrusion=protrusion, coverage_gap=gap,
                          coverage_p99=p99, seconds=0.0)
