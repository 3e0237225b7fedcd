"""Convex collision pieces of a URDF link's mesh: its hull, or a decomposition, cached on disk.

FCL gives penetration depths only for convex bodies, so every collision mesh becomes convex
pieces. By default a mesh becomes its convex hull and the hull's protrusion (how far it sticks out
of the real mesh) is measured and reported (`scopt inspect`). With decomposition on
(SCOPT_MESH_DECOMPOSITION=on), a mesh whose hull sticks out more than `MAX_PROTRUSION`
(1 mm) is decomposed with CoACD and every piece is trimmed until no piece sticks out of the
real mesh by more than 1 mm (the rule of the shipped Panda's link6, `tools/convert_panda.py`).
It is off by default because it is slow the first time (minutes per mesh: 30 min for the
UR5 of example-robot-data on a loaded 2-core machine) and multiplies the collision bodies
(UR5: 62 bodies, 1144 self pairs, against 8 and 28); once cached a load takes 0.2 s. Pieces with more than `MAX_PIECE_VERTICES` vertices are
simplified to a hull of a subset of their vertices (inside the piece, so never further
out). The under-coverage (mesh surface left outside every piece) is measured and reported.

Conversions are cached in `cache_dir()` keyed by the mesh file's content, the scale and the
parameters here, so a second load reads a small file instead of converting again. All
lengths are in m.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy import ndimage
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection, cKDTree

#: m: no piece may lie further than this outside the real mesh (and the hull is kept within it)
MAX_PROTRUSION = 1e-3
#: most vertices of one convex piece (more cost time in every FCL query)
MAX_PIECE_VERTICES = 200
#: CoACD settings for the automatic decomposition (CoACD scales the mesh into a unit box,
#: so `threshold`, the concavity allowed, is relative to the mesh's size); seeded
COACD_SETTINGS = {"threshold": 0.05, "max_convex_hull": 12, "preprocess_mode": "auto", "preprocess_resolution": 30,
                  "resolution": 1000, "mcts_nodes": 10, "mcts_iterations": 50, "mcts_max_depth": 2, "pca": False,
                  "merge": True, "seed": 0}
#: bump when the conversion changes: older cache entries are then not read
CACHE_VERSION = 1
VOXEL = 0.5e-3  # m: finest voxel of the inside/outside classification of an open mesh
MAX_VOXELS_PER_AXIS = 400  # a coarser voxel for large meshes keeps the grid small
CLOSE = 2  # crack-sealing dilation, voxels
N_SAMPLES = 20000  # surface samples per piece in the final check
SNAP = 0.2e-3  # m: vertex snapping radius when simplifying decomposed pieces
HULL_SAMPLES = 1000  # hull surface samples deciding whether the hull is close enough to the mesh


# --------------------------------------------------------------------------- geometry


def _chunk(triangles: int) -> int:
    """Points per block of a points x triangles computation: about 2 million pairs a block."""
    return int(max(1, min(256, 2_000_000 // max(1, triangles))))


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


def winding_number(points, tris, chunk=None):
    """Generalised winding number of a triangle mesh at points (van Oosterom-Strackee)."""
    points = np.asarray(points, float)
    chunk = chunk or _chunk(len(tris))
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk, None, :]
        a = tris[None, :, 0] - p
        b = tris[None, :, 1] - p
        c = tris[None, :, 2] - p
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = (a * np.cross(b, c)).sum(-1)
        den = la * lb * lc + (a * b).sum(-1) * lc + (b * c).sum(-1) * la + (c * a).sum(-1) * lb
        out[s:s + chunk] = np.arctan2(det, den).sum(1) / (2 * np.pi)
    return out


class VoxelSolid:
    """Inside/outside classification of an open triangle soup on a voxel grid."""

    def __init__(self, mesh, h=VOXEL, close=CLOSE):
        pad = 4 * close + 4
        self.h = h
        self.lo = mesh.bounds[0] - pad * h
        self.shape = np.ceil((mesh.bounds[1] + pad * h - self.lo) / h).astype(int) + 1
        wall = np.zeros(self.shape, bool)
        for t in mesh.triangles:  # rasterise by barycentric sampling, spacing < h/3
            L = max(np.linalg.norm(t[1] - t[0]), np.linalg.norm(t[2] - t[0]), np.linalg.norm(t[2] - t[1]))
            k = int(np.ceil(L / (h / 3))) + 1
            i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
            m = i + j <= k
            p = t[0] + np.outer(i[m] / k, t[1] - t[0]) + np.outer(j[m] / k, t[2] - t[0])
            idx = np.floor((p - self.lo) / h).astype(int)
            wall[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        sealed = ndimage.binary_dilation(wall, iterations=close) if close else wall
        lab, _ = ndimage.label(~sealed)
        border = np.unique(np.concatenate([lab[0].ravel(), lab[-1].ravel(), lab[:, 0].ravel(),
                                           lab[:, -1].ravel(), lab[:, :, 0].ravel(), lab[:, :, -1].ravel()]))
        outside = np.isin(lab, border[border > 0])
        if close:
            outside = ndimage.binary_dilation(outside, iterations=close)
        self.interior = ~wall & ~outside
        self.volume = self.interior.sum() * h ** 3

    def inside(self, points):
        idx = np.floor((np.asarray(points) - self.lo) / self.h).astype(int)
        ok = ((idx >= 0) & (idx < self.shape)).all(1)
        idx = np.clip(idx, 0, self.shape - 1)
        return ok & self.interior[idx[:, 0], idx[:, 1], idx[:, 2]]


class Original:
    """The original collision mesh: surface distance and inside test."""

    def __init__(self, mesh):
        self.mesh = mesh
        self.tris = mesh.triangles
        self.watertight = bool(mesh.is_watertight and mesh.is_winding_consistent)
        if self.watertight:
            self.solid = None
        else:  # a voxel no finer than VOXEL, and at most MAX_VOXELS_PER_AXIS across
            self.solid = VoxelSolid(mesh, h=max(VOXEL, float(np.max(mesh.extents)) / MAX_VOXELS_PER_AXIS))

    def inside(self, points):
        if self.watertight:
            return winding_number(points, self.tris) >= 0.5
        return self.solid.inside(points)

    def protrusion(self, points, return_closest=False):
        """Distance of each point to the original surface if not inside it, else 0."""
        points = np.asarray(points, float)
        d = np.zeros(len(points))
        q = points.copy()
        out = ~self.inside(points)
        if out.any():
            d[out], q[out] = point_triangle_distance(points[out], self.tris, return_closest=True)
        return (d, q) if return_closest else d


def planes_of(h):
    A = h.face_normals.copy()
    return A, (A * h.triangles[:, 0]).sum(1)


def contains(h, points, tol=1e-7, chunk=20000):
    A, b = planes_of(h)
    out = np.empty(len(points), bool)
    for s in range(0, len(points), chunk):
        out[s:s + chunk] = (points[s:s + chunk] @ A.T - b <= tol).all(1)
    return out


def convex_from_halfspaces(A, b):
    """Convex polytope {x : A x <= b} as a trimesh, None if (nearly) empty."""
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
    return trimesh.convex.convex_hull(hs.intersections)


def distance_to_union(points, pieces):
    """Distance from each point to the union of convex pieces (0 inside one)."""
    d = np.zeros(len(points))
    out = ~np.any([contains(h, points) for h in pieces], axis=0)
    if out.any():
        d[out] = np.min([point_triangle_distance(points[out], h.triangles) for h in pieces], axis=0)
    return d


def sample_piece(h, n, seed):
    pts, fid = trimesh.sample.sample_surface(h, n, seed=seed)
    return np.vstack([pts, h.vertices]), np.vstack([h.face_normals[fid], h.vertex_normals])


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
    for it in range(iters):
        s, sn = sample_piece(h, n, seed=it)
        d, q = orig.protrusion(s, return_closest=True)
        done = d.max() <= target or (it > 0 and not cut and d.max() <= limit)
        if done:
            if n >= n_final:
                break
            n = n_final
            continue
        w = witnesses[contains(h, witnesses)]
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
        A, b = planes_of(h)
    return h


def snap_vertices(h, r=SNAP):
    """Hull of the vertices after greedy clustering within radius r."""
    v = h.vertices
    tree = cKDTree(v)
    keep = np.ones(len(v), bool)
    rep = []
    for i in range(len(v)):
        if not keep[i]:
            continue
        nb = tree.query_ball_point(v[i], r)
        keep[nb] = False
        rep.append(v[nb].mean(0))
    return trimesh.convex.convex_hull(np.array(rep))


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


def decompose(mesh, orig: Original, settings: dict = COACD_SETTINGS, surface_samples: int = 150000,
              final_samples: int = N_SAMPLES, cut_samples: int = 4000, log=lambda *a: None) -> list:
    """Convex pieces (trimesh.Trimesh) of `mesh`, none sticking out of it by more than ~0.95 mm.

    1. CoACD (seeded `settings`); 2. each piece replaced by the hull of the original surface
    (samples and vertices) inside it, which removes CoACD's inflation; 3. remaining
    protrusions cut off with planes (`cut_protrusions`); 4. vertices closer than SNAP merged
    when that keeps the piece within the limit; pieces that others cover are dropped.
    """
    import coacd

    coacd.set_log_level("error")
    t0 = time.time()
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), **settings)
    log(f"  coacd: {len(parts)} pieces in {time.time() - t0:.0f} s")
    surf = np.vstack([trimesh.sample.sample_surface(mesh, surface_samples, seed=0)[0], mesh.vertices])
    pieces = []
    for k, (v, _) in enumerate(parts):
        c = trimesh.convex.convex_hull(np.asarray(v))
        w = surf[contains(c, surf, tol=1e-6)]
        if len(w) < 4 or np.linalg.matrix_rank(w - w.mean(0), tol=1e-6) < 3:  # no volume
            continue
        h = trimesh.convex.convex_hull(w)  # step 2: hull of the original surface inside the piece
        t1 = time.time()
        h = cut_protrusions(h, w, orig, n=cut_samples, n_final=final_samples)
        log(f"  piece {k}: trimmed in {time.time() - t1:.1f} s")
        if h is None:
            log(f"  piece {k}: vanished")
            continue
        s = snap_vertices(h)
        if orig.protrusion(sample_piece(s, final_samples, seed=1000 + k)[0]).max() <= 0.95e-3:
            h = s
        log(f"  piece {k}: coacd {len(c.vertices)} verts {c.volume * 1e6:.1f} cm3 -> "
            f"{len(h.vertices)} verts {h.volume * 1e6:.1f} cm3")
        pieces.append(h)
    # drop pieces whose share of the original surface is covered by the others
    for k in range(len(pieces) - 1, -1, -1):
        others = pieces[:k] + pieces[k + 1:]
        mine = surf[contains(pieces[k], surf)]
        mine = mine[::max(1, len(mine) // 3000)]  # a subsample decides
        if len(mine) and others and distance_to_union(mine, others).max() < 0.2e-3:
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
    """True when the environment variable SCOPT_MESH_DECOMPOSITION is 1, on, yes or true (off by default)."""
    return os.environ.get("SCOPT_MESH_DECOMPOSITION", "off").strip().lower() in ("1", "on", "yes", "true")


def _cache_key(content: bytes, scale) -> str:
    params = {"version": CACHE_VERSION, "scale": [round(float(s), 12) for s in scale],
              "decompose": decomposition_enabled(),
              "max_protrusion": MAX_PROTRUSION, "max_piece_vertices": MAX_PIECE_VERTICES, "coacd": COACD_SETTINGS}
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
    content = path.read_bytes()
    entry = cache_dir() / "meshes" / f"{_cache_key(content, scale)}.npz"
    if entry.is_file():
        found = _read_cache(entry)
        if found is not None:
            return found
    t0 = time.perf_counter()
    mesh = read_mesh_file(path, scale)
    conversion = _convert(mesh, str(path), log)
    conversion = MeshConversion(**{**asdict(conversion), "seconds": time.perf_counter() - t0})
    _write_cache(entry, conversion)
    return conversion


def _hull_protrusion(mesh, hull) -> float:
    """How far (m) the hull's surface gets from the mesh's surface (sampled): 0 for a convex mesh."""
    n = int(max(200, min(HULL_SAMPLES, 3e7 // max(1, len(mesh.faces)))))
    samples = trimesh.sample.sample_surface(hull, n, seed=0)[0]
    return float(point_triangle_distance(samples, mesh.triangles).max())


def _coverage(mesh, pieces) -> tuple:
    """(max, 99th percentile) distance (m) of mesh surface samples and vertices outside every piece."""
    points = np.vstack([trimesh.sample.sample_surface(mesh, 5000, seed=3)[0], mesh.vertices])
    gap = distance_to_union(points, pieces)
    return float(gap.max()), float(np.percentile(gap, 99))


def _convert(mesh, source: str, log) -> MeshConversion:
    from .geometry import ConvexMesh

    ConvexMesh.from_points(mesh.vertices)  # ModelError (a ValueError) when the mesh spans no volume
    hull = mesh.convex_hull
    hull_protrusion = _hull_protrusion(mesh, hull) if len(mesh.faces) else 0.0
    method, pieces, protrusion = "hull", [hull], hull_protrusion
    if hull_protrusion > MAX_PROTRUSION and decomposition_enabled():
        try:
            import coacd  # noqa: F401
        except ImportError:
            log(f"{source}: the convex hull sticks out {hull_protrusion * 1e3:.1f} mm, but CoACD is missing "
                "(pip install 'scopt[decompose]' or pip install coacd): the hull is used")
        else:
            orig = Original(mesh)
            found = decompose(mesh, orig, surface_samples=30000, final_samples=4000, cut_samples=1000, log=log)
            if found:
                method, pieces = "decomposition", found
                protrusion = max(float(orig.protrusion(sample_piece(p, 8000, seed=77 + k)[0]).max())
                                 for k, p in enumerate(pieces))
    bounded = [trimesh.convex.convex_hull(bounded_hull(p.vertices)) for p in pieces]
    gap, p99 = _coverage(mesh, bounded)
    return MeshConversion(source=source, method=method, pieces=tuple(np.asarray(p.vertices, float) for p in bounded),
                          mesh_vertices=len(mesh.vertices), hull_vertices=len(hull.vertices),
                          hull_protrusion=hull_protrusion, protrusion=protrusion, coverage_gap=gap,
                          coverage_p99=p99, seconds=0.0)
