"""An interactive 3D view of a trajectory: one self-contained, offline HTML file.

    from scopt.view3d import trajectory_html
    html = trajectory_html(problem, positions, times=None)   # times (K,) s for a timed trajectory

The page shows the obstacles and the robot's collision bodies (the shapes scopt checks),
the end-effector path, and the closest approach of the dense check (a red segment between
the two witness points, labelled with the distance and the pair, and a translucent red robot
where it comes closest). The robot moves along the
trajectory: play/pause, a time slider (seconds for a timed trajectory, waypoints otherwise);
orbit, zoom and pan with the mouse (plotly's 3D scene). Everything the page needs is inside
it: plotly.js (its offline bundle, from the `plotly` package: pip install 'scopt[view]'),
the geometry and one pose per body and frame; the page computes the moving vertices itself,
which keeps the file small (plotly.js is most of its ~5 MB).
"""

from __future__ import annotations

import html as html_lib
import json

import numpy as np

from .errors import ScoptError

__all__ = ["ViewUnavailable", "trajectory_html"]

#: distance within which the closest approach is computed exactly and marked, m
_NEAR = 0.1
PLOTLY_HINT = "the HTML view needs plotly (for its offline plotly.js bundle): pip install 'scopt[view]'"


class ViewUnavailable(ScoptError):
    """plotly is not installed (the message says how to install it)."""


def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:
        raise ViewUnavailable(PLOTLY_HINT) from None
    return get_plotlyjs()


def _convex_triangles(points: np.ndarray) -> tuple:
    """(vertices (V, 3), triangles (T, 3)) of the convex hull of points (P, 3)."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(np.round(np.asarray(points, float), 9), axis=0)
    try:
        hull = ConvexHull(pts)
    except QhullError:  # flat: thicken by a hair
        pts = np.vstack([pts, pts + 1e-5])
        hull = ConvexHull(pts, qhull_options="QJ")
    used = np.unique(hull.simplices)
    remap = -np.ones(len(pts), int)
    remap[used] = np.arange(len(used))
    return pts[used], remap[hull.simplices]


def _shape_mesh(shape, sides: int = 20) -> tuple:
    """(vertices, triangles) drawing a convex shape in its own frame."""
    return _convex_triangles(np.vstack(shape.surface_polygons(sides)))


def _frame_positions(positions, times, max_frames: int) -> tuple:
    """(frame times (F,), configurations (F, n), unit): the trajectory resampled for display:
    at most `max_frames` frames evenly in time (timed) or along the densified path."""
    from .validate import interpolate

    q = np.asarray(positions, float)
    if times is None:
        dense, t = interpolate(q, 0.02)
        unit = "waypoint"
    else:
        dense, t = q, np.asarray(times, float)
        unit = "s"
    count = int(min(max_frames, max(2, len(t))))
    ft = np.linspace(t[0], t[-1], count)
    fq = np.column_stack([np.interp(ft, t, dense[:, j]) for j in range(q.shape[1])])
    return ft, fq, unit


def _closest_approach(problem, positions, resolution: float) -> dict | None:
    """{"a", "b" (3,) witness points, "distance" m, "pair", "state" (n,)} at the smallest
    clearance of the dense check (at `resolution` rad), or None when nothing is near."""
    from .validate import interpolate, validate

    report = validate(problem, positions, resolution, query_distance=_NEAR)
    states, _ = interpolate(np.asarray(positions, float), resolution)
    if len(states) != len(report.clearance) or not len(states):
        return None
    s = int(np.argmin(report.clearance))
    contacts = problem.world.distances(states[s], query_distance=max(report.clearance[s], 0) + 1e-3)
    if not len(contacts):
        return None
    i = int(np.argmin(contacts.distance))
    return {"a": contacts.point[i].tolist(), "b": contacts.other_point[i].tolist(),
            "distance": float(contacts.distance[i]), "pair": problem.world.describe_pair(contacts, i),
            "state": states[s].tolist()}


def _mesh_trace(vertices, triangles, color, opacity, name, flat=True) -> dict:
    v = np.asarray(vertices)
    return {"type": "mesh3d", "x": _r(v[:, 0]), "y": _r(v[:, 1]), "z": _r(v[:, 2]),
            "i": triangles[:, 0].tolist(), "j": triangles[:, 1].tolist(), "k": triangles[:, 2].tolist(),
            "color": color, "opacity": opacity, "name": name, "flatshading": flat, "hoverinfo": "name",
            "showlegend": False, "lighting": {"ambient": 0.55, "diffuse": 0.8, "specular": 0.2}}


def _r(values, digits: int = 5) -> list:
    return np.round(np.asarray(values, float), digits).tolist()


def trajectory_html(problem, positions, times=None, *, title: str | None = None, max_frames: int = 240,
                    resolution: float = 0.01) -> str:
    """The HTML page (text) of a trajectory of `problem`: positions (K, n) (waypoints, or
    samples at `times` (K,) s); the closest approach of the dense check at `resolution`
    (rad) is marked; at most `max_frames` animation frames."""
    from .viz import end_effector_link

    robot, world = problem.robot, problem.world
    q = np.asarray(positions, float)
    plotly_js = _plotly_js()
    ft, fq, unit = _frame_positions(q, times, max_frames)

    traces = []
    for ob in world.obstacles:
        v, tri = _shape_mesh(ob.shape)
        v = v @ ob.pose[:3, :3].T + ob.pose[:3, 3]
        traces.append(_mesh_trace(v, tri, "#9aa5b1", 0.35, ob.name))

    # the robot: one mesh of every collision body, posed by the page per frame
    bodies = robot.collision_bodies
    local, tris, offset, body_of = [], [], 0, []
    for b_index, body in enumerate(bodies):
        v, tri = _shape_mesh(body.shape, sides=16)
        local.append(v)
        tris.append(tri + offset)
        body_of.append(np.full(len(v), b_index))
        offset += len(v)
    local_v = np.vstack(local) if local else np.zeros((0, 3))
    tri_all = np.vstack(tris) if tris else np.zeros((0, 3), int)
    frames = robot.forward_kinematics(fq)  # (F, L, 4, 4)
    poses = np.array([[frames[f, b.link_index] @ b.origin for b in bodies] for f in range(len(fq))])  # (F, B, 4, 4)
    pose_data = _r(poses[:, :, :3, :].reshape(len(fq), len(bodies), 12), 5)
    robot_trace = _mesh_trace(np.zeros((len(local_v), 3)), tri_all, "#2f6db5", 1.0, robot.name)
    robot_index = len(traces)
    traces.append(robot_trace)

    ee = end_effector_link(robot)
    from .validate import interpolate

    dense, _ = interpolate(q, 0.02)
    path = robot.link_position(dense, ee)
    traces.append({"type": "scatter3d", "mode": "lines", "x": _r(path[:, 0]), "y": _r(path[:, 1]),
                   "z": _r(path[:, 2]), "line": {"color": "#e07b00", "width": 5}, "name": f"{ee} path",
                   "hoverinfo": "name", "showlegend": True})
    ee_frames = robot.link_position(fq, ee)
    ee_index = len(traces)
    traces.append({"type": "scatter3d", "mode": "markers", "x": [float(ee_frames[0, 0])],
                   "y": [float(ee_frames[0, 1])], "z": [float(ee_frames[0, 2])],
                   "marker": {"size": 4, "color": "#e07b00"}, "name": ee, "hoverinfo": "name", "showlegend": False})
    closest = _closest_approach(problem, q, resolution)
    note = ""
    if closest is not None:
        a, b = closest["a"], closest["b"]
        label = f"closest {closest['distance'] * 1000:.1f} mm: {closest['pair']}"
        traces.append({"type": "scatter3d", "mode": "lines+markers", "x": [a[0], b[0]], "y": [a[1], b[1]],
                       "z": [a[2], b[2]], "line": {"color": "#d62728", "width": 10},
                       "marker": {"size": 7, "color": "#d62728", "symbol": "diamond"}, "name": label,
                       "hoverinfo": "name", "showlegend": True})
        if len(local_v):  # the robot where it comes closest, as a translucent ghost
            frame = robot.forward_kinematics(np.asarray(closest["state"]))
            bo = np.concatenate(body_of)
            T = np.array([frame[b.link_index] @ b.origin for b in bodies])[bo]
            ghost = np.einsum("vij,vj->vi", T[:, :3, :3], local_v) + T[:, :3, 3]
            g = _mesh_trace(ghost, tri_all, "#d62728", 0.18, "the robot at the closest approach")
            g["showlegend"] = True
            traces.append(g)
        note = label
    else:
        note = f"nothing within {_NEAR * 1000:.0f} mm along the path"

    lo, hi = _scene_bounds(world, path, poses, local_v, body_of)
    layout = {
        "title": {"text": html_lib.escape(title or problem.name or "trajectory")},
        "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
        "showlegend": True, "legend": {"x": 0.01, "y": 0.98},
        "uirevision": "keep",
        "scene": {"aspectmode": "data", "xaxis": {"title": "x (m)", "range": [lo[0], hi[0]]},
                  "yaxis": {"title": "y (m)", "range": [lo[1], hi[1]]},
                  "zaxis": {"title": "z (m)", "range": [lo[2], hi[2]]},
                  "camera": {"eye": {"x": -0.5, "y": -1.9, "z": 0.8}}},
    }
    data = {"traces": traces, "layout": layout, "robotIndex": robot_index, "eeIndex": ee_index,
            "local": _r(local_v, 5), "bodyOf": np.concatenate(body_of).tolist() if body_of else [],
            "poses": pose_data, "times": _r(ft, 4), "ee": _r(ee_frames, 5), "unit": unit,
            "duration": float(ft[-1] - ft[0])}
    return _PAGE.format(title=html_lib.escape(title or problem.name or "trajectory"), plotly=plotly_js,
                        data=json.dumps(data, separators=(",", ":")).replace("</", "<\\/"),
                        note=html_lib.escape(note), unit=unit)


def _scene_bounds(world, path, poses, local_v, body_of) -> tuple:
    """A box (lo, hi) around everything drawn, with a small margin, m."""
    pts = [path]
    for ob in world.obstacles:
        pts.append(ob.shape.hull_points() @ ob.pose[:3, :3].T + ob.pose[:3, 3])
    if len(local_v):
        bo = np.concatenate(body_of)
        for f in np.unique(np.linspace(0, len(poses) - 1, 12).astype(int)):
            T = poses[f][bo]  # (V, 4, 4)
            pts.append(np.einsum("vij,vj->vi", T[:, :3, :3], local_v) + T[:, :3, 3])
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.05 * max(float((hi - lo).max()), 0.1)
    return (lo - pad).round(3).tolist(), (hi + pad).round(3).tolist()


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
 body {{ margin: 0; font-family: sans-serif; background: #fafafa; }}
 #view {{ width: 100vw; height: calc(100vh - 56px); }}
 #controls {{ height: 56px; display: flex; align-items: center; gap: 12px; padding: 0 16px; box-sizing: border-box; }}
 #time {{ flex: 1; }}
 #label {{ min-width: 11em; font-variant-numeric: tabular-nums; }}
 #note {{ color: #d62728; }}
</style>
<script>{plotly}</script>
</head><body>
<div id="view"></div>
<div id="controls">
 <button id="play" type="button">play</button>
 <input id="time" type="range" min="0" max="1" step="1" value="0" aria-label="time">
 <span id="label"></span><span id="note">{note}</span>
</div>
<script id="scopt-data" type="application/json">{data}</script>
<script>
(function () {{
  const D = JSON.parse(document.getElementById("scopt-data").textContent);
  const div = document.getElementById("view");
  const slider = document.getElementById("time");
  const label = document.getElementById("label");
  const button = document.getElementById("play");
  const F = D.times.length, V = D.local.length;
  slider.max = String(F - 1);
  function vertices(f) {{
    const P = D.poses[f], x = new Array(V), y = new Array(V), z = new Array(V);
    for (let v = 0; v < V; v++) {{
      const T = P[D.bodyOf[v]], p = D.local[v];
      x[v] = T[0] * p[0] + T[1] * p[1] + T[2] * p[2] + T[3];
      y[v] = T[4] * p[0] + T[5] * p[1] + T[6] * p[2] + T[7];
      z[v] = T[8] * p[0] + T[9] * p[1] + T[10] * p[2] + T[11];
    }}
    return [x, y, z];
  }}
  function text(f) {{
    const t = D.times[f];
    return D.unit === "s" ? "t = " + t.toFixed(2) + " s / " + D.duration.toFixed(2) + " s"
                          : "waypoint " + t.toFixed(1) + " / " + D.duration.toFixed(0);
  }}
  let current = 0;
  function show(f) {{
    current = f;
    const xyz = vertices(f), e = D.ee[f];
    Plotly.restyle(div, {{x: [xyz[0], [e[0]]], y: [xyz[1], [e[1]]], z: [xyz[2], [e[2]]]}}, [D.robotIndex, D.eeIndex]);
    slider.value = String(f);
    label.textContent = text(f);
  }}
  const first = vertices(0);
  D.traces[D.robotIndex].x = first[0]; D.traces[D.robotIndex].y = first[1]; D.traces[D.robotIndex].z = first[2];
  Plotly.newPlot(div, D.traces, D.layout, {{responsive: true, displaylogo: false}}).then(function () {{
    label.textContent = text(0);
    document.body.dataset.ready = "1";
  }});
  slider.addEventListener("input", function () {{ stop(); show(parseInt(slider.value, 10)); }});
  let playing = false, startWall = 0, startTime = 0;
  const speed = D.unit === "s" ? 1.0 : Math.max(D.duration / 4.0, 1e-9);  // waypoints per second
  function tick(now) {{
    if (!playing) return;
    const t = D.times[0] + startTime + (now - startWall) / 1000 * speed;
    let f = current;
    while (f < F - 1 && D.times[f + 1] <= t) f++;
    if (f !== current) show(f);
    if (f >= F - 1) {{ stop(); return; }}
    requestAnimationFrame(tick);
  }}
  function stop() {{ playing = false; button.textContent = "play"; }}
  button.addEventListener("click", function () {{
    if (playing) {{ stop(); return; }}
    if (current >= F - 1) show(0);
    playing = true; button.textContent = "pause";
    startWall = performance.now(); startTime = D.times[current] - D.times[0];
    requestAnimationFrame(tick);
  }});
}})();
</script>
</body></html>
"""
