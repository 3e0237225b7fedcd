#!/usr/bin/env python3
"""Build scopt's shipped Franka Emika Panda description from the upstream one.

Usage::

    python tools/convert_panda.py [SOURCE_DIR] [--out OUT_DIR]

SOURCE_DIR (default ``../shared/data/panda`` relative to the repository root)
holds ``panda.urdf``, ``panda.srdf``, ``LICENSE`` and ``meshes/collision/*.obj``
(the Franka Panda description of franka_ros as repackaged by
robowflex_resources / MotionBenchMaker).  OUT_DIR defaults to
``scopt/robots/panda``.  The script writes

* ``panda.urdf``  -- same links, joints, origins, axes and limits as the source;
  ``<visual>`` elements dropped; every ``<collision>`` mesh replaced by convex
  meshes ``meshes/<mesh>.obj`` (one ``<collision>`` element per convex piece,
  the source ``<origin>`` kept);
* ``meshes/*.obj`` -- the convex hull of each collision mesh that is convex up
  to duplicated vertices, and a convex decomposition of ``link6`` (which is a
  non-watertight triangle soup whose hull sticks out ~18 mm) into a few pieces;
* ``spheres.yaml`` -- a few bounding spheres per link (broadphase);
* ``panda.srdf``, ``LICENSE`` (copies) and ``NOTICE.md`` (attribution).

Every shipped convex piece is checked not to stick out of the original mesh by
more than ``--max-protrusion`` (1 mm): its surface is sampled (20k points plus
all vertices), the points that are not inside the original solid are taken
and their unsigned distance to the original surface is measured.  "Inside" is

* for watertight originals: generalised winding number >= 0.5;
* for link6 (open, self-overlapping soup, inconsistent shells): a voxel solid.
  The triangles are rasterised into a 0.5 mm grid ("wall" voxels), the wall is
  dilated by 2 voxels to seal the cracks of the soup, the outside is flood-filled
  (6-connected) from the grid border and dilated back by 2 voxels.  Only points
  in voxels that are neither wall nor outside count as inside; points in wall
  voxels are measured like outside points (conservative: they lie within a
  voxel diagonal, 0.87 mm, of the surface anyway).

The link6 decomposition:

1. CoACD (seeded, fixed settings below) on the raw soup -- its manifold
   preprocessing seals the cracks but inflates the shape by about one voxel
   (3-4 mm), and its concavity threshold lets pieces bridge shallow recesses.
2. Each CoACD piece is replaced by the convex hull of the *original* surface
   (dense surface samples and vertices) that lies inside it, which removes the
   inflation and keeps the pieces overlapping where they meet.
3. Remaining protrusions (shallow recesses and slots bridged by a piece) are
   cut off with planes: for the worst protruding sample p with closest surface
   point q, candidate planes through q + 0.4 mm with normals (p - q), the piece
   facet normal at p, and their mean are tried; the one that cuts least deep
   into the original surface inside that piece is kept.  Repeated until the
   piece passes the check with margin.
4. Pieces are simplified by snapping vertices closer than 0.2 mm.

Coverage of link6 is reported as the distance from each original vertex to the
union of the pieces (0 inside a piece).

Exit status is non-zero if any protrusion exceeds the limit, link6 coverage is
worse than ``--max-coverage-gap``, or the written URDF's kinematics differ
from the source.
"""
from __future__ import annotations

import argparse
import copy
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

# The geometry (distances, inside tests, the trimmed CoACD decomposition) lives in scopt.meshes,
# which decomposes the non-convex meshes of any URDF the same way.
from scopt.meshes import (N_SAMPLES, Original, convex_from_halfspaces, decompose,
                          distance_to_union, planes_of, sample_piece)

# CoACD settings for link6 (CoACD normalises the mesh to a unit box, so the
# concavity threshold is relative to the ~0.18 m extent of the link).
COACD_SETTINGS = dict(
    threshold=0.05,
    max_convex_hull=6,
    preprocess_mode="auto",
    preprocess_resolution=50,
    resolution=2000,
    mcts_nodes=20,
    mcts_iterations=150,
    mcts_max_depth=3,
    pca=False,
    merge=True,
    seed=0,
)
DECOMPOSE = {"link6"}  # meshes that are not convex


# --------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------

def clean_hull(points, decimals=6):
    """Closed, outward-oriented triangulated convex hull of points rounded to 10^-decimals m."""
    from scipy.spatial import ConvexHull

    pts = np.unique(np.round(np.asarray(points, float), decimals), axis=0)
    ch = ConvexHull(pts)
    used, f = np.unique(ch.simplices, return_inverse=True)
    f = f.reshape(-1, 3)
    v = pts[used]
    t = v[f]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    flip = (n * ch.equations[:, :3]).sum(1) < 0
    f[flip] = f[flip][:, ::-1]
    return trimesh.Trimesh(v, f, process=False)


def write_obj(path, h, comment):
    h = clean_hull(h.vertices)
    if not (h.is_watertight and h.is_winding_consistent and h.volume > 0):
        raise RuntimeError(f"{path}: hull is not a closed outward-facing surface")
    c = h.vertices.mean(0)
    out = ((h.triangles_center - c) * h.face_normals).sum(1)
    if (out <= 0).any():
        raise RuntimeError(f"{path}: inward-facing triangle")
    lines = [f"# {comment}", f"# {len(h.vertices)} vertices, {len(h.faces)} triangles, convex, outward-facing"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in h.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in h.faces]
    path.write_text("\n".join(lines) + "\n")
    return h


def check_reload(path, h):
    m = trimesh.load(path, force="mesh", process=False)
    if not (len(m.vertices) == len(h.vertices) and len(m.faces) == len(h.faces) and m.is_watertight
            and m.is_winding_consistent and m.volume > 0):
        raise RuntimeError(f"{path}: reloaded mesh is not the closed convex surface written")
    return m


def floats(s, default="0 0 0"):
    return [float(x) for x in (s if s is not None else default).split()]


def joint_signature(j):
    o = j.find("origin")
    a = j.find("axis")
    lim = j.find("limit")
    mim = j.find("mimic")
    return dict(
        type=j.get("type"),
        parent=j.find("parent").get("link"),
        child=j.find("child").get("link"),
        xyz=floats(o.get("xyz") if o is not None else None),
        rpy=floats(o.get("rpy") if o is not None else None),
        axis=floats(a.get("xyz") if a is not None else None, "1 0 0"),
        limit={k: float(v) for k, v in lim.attrib.items()} if lim is not None else None,
        mimic=dict(mim.attrib) if mim is not None else None,
    )


def canon(el):
    """Whitespace-insensitive structure of an element, for comparisons."""
    return (el.tag, sorted(el.attrib.items()), (el.text or "").strip(), [canon(c) for c in el])


def compare_urdfs(src, dst, out_dir):
    """Return a list of differences in kinematics / names / collision origins."""
    errs = []
    rs, rd = ET.parse(src).getroot(), ET.parse(dst).getroot()
    ls = [l.get("name") for l in rs.findall("link")]
    ld = [l.get("name") for l in rd.findall("link")]
    if ls != ld:
        errs.append(f"links differ: {ls} vs {ld}")
    js = {j.get("name"): joint_signature(j) for j in rs.findall("joint")}
    jd = {j.get("name"): joint_signature(j) for j in rd.findall("joint")}
    if list(js) != list(jd):
        errs.append(f"joints differ: {list(js)} vs {list(jd)}")
    for name, a in js.items():
        b = jd.get(name)
        if b is None:
            continue
        for key in a:
            va, vb = a[key], b[key]
            same = np.allclose(va, vb, rtol=0, atol=0) if isinstance(va, list) else va == vb
            if not same:
                errs.append(f"joint {name}: {key} {va} != {vb}")
    for l_src, l_dst in zip(rs.findall("link"), rd.findall("link")):
        name = l_src.get("name")
        if l_dst.find("visual") is not None:
            errs.append(f"link {name}: visual left in")
        o_src = {tuple(floats(c.find("origin").get("xyz") if c.find("origin") is not None else None)
                       + floats(c.find("origin").get("rpy") if c.find("origin") is not None else None))
                 for c in l_src.findall("collision")}
        o_dst = {tuple(floats(c.find("origin").get("xyz") if c.find("origin") is not None else None)
                       + floats(c.find("origin").get("rpy") if c.find("origin") is not None else None))
                 for c in l_dst.findall("collision")}
        if o_src != o_dst:
            errs.append(f"link {name}: collision origins {o_src} != {o_dst}")
        if bool(l_src.findall("collision")) != bool(l_dst.findall("collision")):
            errs.append(f"link {name}: collision presence differs")
        for c in l_dst.findall("collision"):
            fn = c.find("geometry/mesh").get("filename")
            if not (out_dir / fn).is_file():
                errs.append(f"link {name}: mesh {fn} missing")
        for tag in ("inertial", "contact"):
            a, b = l_src.find(tag), l_dst.find(tag)
            if (a is None) != (b is None) or (a is not None and canon(a) != canon(b)):
                errs.append(f"link {name}: {tag} differs")
    return errs


def rpy_matrix(r, p, y):
    """URDF fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def enclosing_sphere(points, iters=2000):
    """Approximate minimal enclosing sphere (Badoiu-Clarkson); the radius is exact for the centre."""
    c = points.mean(0)
    for i in range(1, iters + 1):
        far = points[np.argmax(((points - c) ** 2).sum(1))]
        c = c + (far - c) / (i + 1)
    return c, float(np.sqrt(((points - c) ** 2).sum(1).max()))


def link_spheres(pieces, max_spheres=4):
    """Spheres whose union contains every convex piece (link-frame vertices).

    The link is cut into k slabs along its principal axis; each slab's part of
    every piece is a convex polytope, and one sphere encloses all of their
    vertices.  k is chosen to minimise total sphere volume, with a 15 % charge
    per extra sphere.
    """
    allv = np.vstack([h.vertices for h in pieces])
    axis = np.linalg.svd(allv - allv.mean(0))[2][0]
    t = allv @ axis
    best = None
    for k in range(1, max_spheres + 1):
        cuts = np.linspace(t.min(), t.max(), k + 1)
        spheres = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            verts = []
            for h in pieces:
                A, off = planes_of(h)
                part = convex_from_halfspaces(np.vstack([A, axis, -axis]), np.r_[off, b + 1e-9, -a + 1e-9])
                if part is not None:
                    verts.append(part.vertices)
                else:  # thin sliver: keep the piece's own vertices within the slab
                    tv = h.vertices @ axis
                    verts.append(h.vertices[(tv >= a - 1e-3) & (tv <= b + 1e-3)])
            verts = np.vstack(verts)
            if len(verts):
                spheres.append(enclosing_sphere(verts))
        cost = sum(r ** 3 for _, r in spheres) * (1 + 0.15 * (len(spheres) - 1))
        if best is None or cost < best[0]:
            best = (cost, spheres)
    return best[1]


def check_spheres(link_pieces, spheres):
    """Largest distance (m) by which a sample of a link's pieces lies outside its spheres."""
    worst = 0.0
    for link, pieces in link_pieces.items():
        c = np.array([c for c, _ in spheres[link]])
        r = np.array([r for _, r in spheres[link]])
        for k, h in enumerate(pieces):
            pts = sample_piece(h, 5000, seed=7 + k)[0]
            gap = (np.linalg.norm(pts[:, None] - c[None], axis=-1) - r[None]).min(1)
            worst = max(worst, gap.max())
    return worst


def write_spheres(path, link_pieces):
    spheres = {}
    lines = ["# Bounding spheres per link for a broadphase, generated by tools/convert_panda.py.",
             "# Link frame, metres.  The union of a link's spheres contains all of its shipped",
             "# collision pieces (collision <origin> applied).  Links without collision geometry",
             "# are omitted."]
    for link, pieces in link_pieces.items():
        lines.append(f"{link}:")
        spheres[link] = []
        for c, r in link_spheres(pieces):
            c = np.round(c, 5)
            r = np.ceil((r + 1e-5) * 1e5) / 1e5  # rounded centre: grow the radius to stay enclosing
            spheres[link].append((c, r))
            lines.append(f"  - {{center: [{c[0]:.5f}, {c[1]:.5f}, {c[2]:.5f}], radius: {r:.5f}}}")
    path.write_text("\n".join(lines) + "\n")
    return spheres


def pieces_per_link(urdf_path):
    """Convex pieces of every link in the link frame, read back from the written URDF."""
    out = {}
    for link in ET.parse(urdf_path).getroot().findall("link"):
        pieces = []
        for c in link.findall("collision"):
            m = trimesh.load(urdf_path.parent / c.find("geometry/mesh").get("filename"), force="mesh", process=False)
            o = c.find("origin")
            xyz = floats(o.get("xyz") if o is not None else None)
            rpy = floats(o.get("rpy") if o is not None else None)
            v = m.vertices @ rpy_matrix(*rpy).T + xyz
            pieces.append(trimesh.convex.convex_hull(v))
        if pieces:
            out[link.get("name")] = pieces
    return out


NOTICE = """\
# Franka Emika Panda description -- attribution

The files in this folder are derived from the Franka Emika Panda robot
description of [franka_ros](https://github.com/frankaemika/franka_ros)
(Copyright Franka Emika GmbH), in the repackaged form distributed with
robowflex_resources and used by MotionBenchMaker.  It is licensed under the
Apache License, Version 2.0; see `LICENSE` in this folder.

## Modifications

Made by `tools/convert_panda.py` of scopt, which regenerates every file here:

* `panda.urdf`: kinematics (links, joints, origins, axes, limits, names,
  inertials) unchanged; `<visual>` elements removed (visual meshes are not
  shipped); each collision mesh replaced by convex meshes in `meshes/`.
* `meshes/*.obj` except `link6_*`: convex hulls of the original collision
  meshes (which are convex once duplicate vertices are merged).
* `meshes/link6_*.obj`: a convex decomposition of the original (non-convex,
  non-watertight) `link6` collision mesh, computed with CoACD and trimmed so
  that no piece sticks out of the original mesh by more than 1 mm.
* `spheres.yaml`: bounding spheres per link (new), derived from the meshes.
* `panda.srdf`, `LICENSE`: unmodified copies.
"""


def build_urdf(src_urdf, mesh_files):
    """mesh_files: original mesh basename -> list of shipped relative paths."""
    root = ET.parse(src_urdf).getroot()
    robot = copy.deepcopy(root)
    robot.insert(0, ET.Comment(
        " Generated by tools/convert_panda.py from the franka_ros Panda description (Apache-2.0, see "
        "NOTICE.md). Kinematics as upstream; collision meshes replaced by convex pieces. Do not edit by hand. "))
    for link in robot.findall("link"):
        for v in link.findall("visual"):
            link.remove(v)
        for c in link.findall("collision"):
            idx = list(link).index(c)
            link.remove(c)
            base = Path(c.find("geometry/mesh").get("filename")).stem
            files = mesh_files[base]
            for k, fn in enumerate(files):
                new = ET.Element("collision")
                if len(files) > 1:
                    new.set("name", f"{link.get('name')}_{k}")
                o = c.find("origin")
                if o is not None:
                    new.append(copy.deepcopy(o))
                g = ET.SubElement(new, "geometry")
                ET.SubElement(g, "mesh", filename=fn)
                link.insert(idx + k, new)
    for el in robot.iter():  # normalise the upstream whitespace
        if len(el):
            el.text = None
        el.tail = None
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


# --------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", nargs="?", default=str(REPO.parent / "shared" / "data" / "panda"))
    ap.add_argument("--out", default=str(REPO / "scopt" / "robots" / "panda"))
    ap.add_argument("--max-protrusion", type=float, default=1.0, help="mm")
    ap.add_argument("--max-coverage-gap", type=float, default=8.0, help="mm (link6)")
    args = ap.parse_args(argv)
    src, out = Path(args.source), Path(args.out)
    log = lambda *a: print(*a, flush=True)  # noqa: E731

    src_urdf = src / "panda.urdf"
    meshes = {}
    for c in ET.parse(src_urdf).getroot().iter("collision"):
        fn = c.find("geometry/mesh").get("filename")
        meshes[Path(fn).stem] = src / fn.replace("package://", "")
    mesh_dir = out / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    for old in mesh_dir.glob("*.obj"):
        old.unlink()

    rows, mesh_files, failures = [], {}, []
    coverage = {}
    for name, path in sorted(meshes.items()):
        log(f"{name}: {path.name}")
        mesh = trimesh.load(path, force="mesh", process=False)
        mesh.merge_vertices()
        orig = Original(mesh)
        if name in DECOMPOSE:
            pieces = decompose(mesh, orig, COACD_SETTINGS, log=log)
        else:
            pieces = [mesh.convex_hull]
        files = []
        for k, h in enumerate(pieces):
            fname = f"{name}_{k}.obj" if name in DECOMPOSE else f"{name}.obj"
            what = (f"convex piece {k} of {len(pieces)} of the Panda {name} collision mesh" if name in DECOMPOSE
                    else f"convex hull of the Panda {name} collision mesh")
            h = write_obj(mesh_dir / fname, h, what + " (franka_ros, Apache-2.0; tools/convert_panda.py)")
            pieces[k] = check_reload(mesh_dir / fname, h)
            files.append(f"meshes/{fname}")
        mesh_files[name] = files
        prot = []
        for k, h in enumerate(pieces):
            pts = sample_piece(h, N_SAMPLES, seed=12345 + k)[0]
            prot.append(orig.protrusion(pts).max() * 1e3)
            rows.append((f"{name}_{k}" if len(pieces) > 1 else name, 1, len(h.vertices), prot[-1]))
        cov = distance_to_union(mesh.vertices, pieces) * 1e3
        coverage[name] = cov
        if len(pieces) > 1:
            rows.append((f"{name} (all)", len(pieces), sum(len(h.vertices) for h in pieces), max(prot)))
        if max(prot) > args.max_protrusion:
            failures.append(f"{name}: protrusion {max(prot):.3f} mm > {args.max_protrusion} mm")
        if name in DECOMPOSE:
            if cov.max() > args.max_coverage_gap:
                failures.append(f"{name}: coverage gap {cov.max():.2f} mm > {args.max_coverage_gap} mm")
            area = distance_to_union(trimesh.sample.sample_surface(mesh, 50000, seed=3)[0], pieces) * 1e3
            coverage[name + " (surface)"] = area
            solid = orig.solid
            log(f"  link volume (voxel solid) {solid.volume * 1e6:.1f} cm3, pieces "
                f"{sum(h.volume for h in pieces) * 1e6:.1f} cm3 (overlapping), hull {mesh.convex_hull.volume * 1e6:.1f} cm3")

    (out / "panda.urdf").write_text(build_urdf(src_urdf, mesh_files))
    link_pieces = pieces_per_link(out / "panda.urdf")
    spheres = write_spheres(out / "spheres.yaml", link_pieces)
    gap = check_spheres(link_pieces, spheres)
    if gap > 0:
        failures.append(f"spheres.yaml: geometry outside the spheres by {gap * 1e3:.3f} mm")
    shutil.copyfile(src / "panda.srdf", out / "panda.srdf")
    shutil.copyfile(src / "LICENSE", out / "LICENSE")
    (out / "NOTICE.md").write_text(NOTICE)

    log("")
    log(f"{'mesh':<14} {'pieces':>6} {'vertices':>8} {'max protrusion (mm)':>20}")
    for r in rows:
        log(f"{r[0]:<14} {r[1]:>6} {r[2]:>8} {r[3]:>20.3f}")
    log("")
    log("coverage: distance from original vertices (and, for link6, 50k surface samples) to the union "
        "of the shipped pieces (mm)")
    for name, cov in sorted(coverage.items()):
        what = "samples" if "surface" in name else "vertices"
        log(f"  {name:<16} max {cov.max():6.3f}  p99 {np.percentile(cov, 99):6.3f}  mean {cov.mean():6.3f}  "
            f">1mm {np.mean(cov > 1) * 100:5.1f}%  >2mm {np.mean(cov > 2) * 100:5.1f}% of {len(cov)} {what}")
    log(f"coacd settings: {COACD_SETTINGS}")
    log("spheres.yaml: " + ", ".join(f"{l.replace('panda_', '')} {len(s)}" for l, s in spheres.items())
        + f"; max outside {max(gap, 0) * 1e3:.3f} mm")

    errs = compare_urdfs(src_urdf, out / "panda.urdf", out)
    for e in errs:
        log("URDF check:", e)
    failures += errs
    if not errs:
        log("URDF check: links, joints (type, parent, child, origin, axis, limits, mimic), inertials and "
            "collision origins match the source")
    total = sum(p.stat().st_size for p in mesh_dir.glob("*.obj"))
    log(f"meshes: {len(list(mesh_dir.glob('*.obj')))} files, {total / 1024:.0f} KiB")
    if failures:
        for f in failures:
            log("FAIL:", f)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
