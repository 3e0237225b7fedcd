"""Pictures of problems and trajectories (matplotlib, an optional extra: pip install 'scopt[plot]').

    from scopt.viz import plot_trajectory
    plot_trajectory(problem, result.positions, "traj.png")

One figure: on the left the scene - for a planar robot (every link frame stays in the z = 0
plane) the obstacles as the plane cuts them, the arm at several waypoints (light to dark) and
the end-effector path; for a 3D robot a 3D rendering of the obstacles and of the robot's
collision bodies at several waypoints (translucent, light to dark), with the end-effector
path. On the right: joint positions, joint velocities (finite differences per waypoint) and
the clearance along the path from the dense check (`scopt.validate`).

matplotlib is imported only inside these functions, and only through its object-oriented
API with the Agg canvas: no window, no global backend switch.
"""

from __future__ import annotations

import numpy as np

from .errors import PlottingUnavailable

__all__ = ["PlottingUnavailable", "end_effector_link", "is_planar", "plot_bench_times", "plot_trajectory",
           "save_figure"]

MATPLOTLIB_HINT = "plotting needs matplotlib: pip install 'scopt[plot]'"


def require_matplotlib():
    """Import matplotlib (raises PlottingUnavailable when it is missing); returns the module."""
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
        from matplotlib.figure import Figure  # noqa: F401
    except ImportError:
        raise PlottingUnavailable(MATPLOTLIB_HINT) from None
    return matplotlib


def _new_figure(size):
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100)
    FigureCanvasAgg(fig)
    return fig


# =========================================================================== robot helpers


def _sample_configurations(robot, count: int, seed: int = 0) -> np.ndarray:
    lower = np.where(np.isfinite(robot.lower), robot.lower, -1.0)
    upper = np.where(np.isfinite(robot.upper), robot.upper, 1.0)
    rng = np.random.default_rng(seed)
    return lower + rng.random((count, robot.dof)) * (upper - lower)


def is_planar(robot, samples: int = 6, tol: float = 1e-9) -> bool:
    """True when every link frame stays in the z = 0 plane with its z axis along world z
    (checked at a few random configurations): the robot moves in the xy plane."""
    frames = robot.forward_kinematics(_sample_configurations(robot, samples))  # (S, L, 4, 4)
    return bool(np.all(np.abs(frames[:, :, 2, 3]) < tol) and np.all(np.abs(frames[:, :, 2, 2] - 1.0) < tol))


def _parent_joints(robot) -> dict:
    """child link -> the URDF joint above it."""
    return {j.child: j for j in robot.joints}


def _chain_links(robot, link) -> list:
    """Links from the root down to `link`."""
    above = _parent_joints(robot)
    out = [link]
    while out[-1] in above:
        out.append(above[out[-1]].parent)
    return out[::-1]


def end_effector_link(robot) -> str:
    """The link whose path is drawn: the deepest link below the most planning-group joints
    (among equally deep ones, a name with grasptarget, tcp, tool, ee or hand is preferred)."""
    above = _parent_joints(robot)
    group = set(robot.joint_names)

    def score(link):
        moved = sum(1 for l in _chain_links(robot, link)[1:] if above[l].name in group)
        return moved, len(_chain_links(robot, link))

    scores = {l: score(l) for l in robot.link_names}
    most = max(s[0] for s in scores.values())
    candidates = [l for l in robot.link_names if scores[l][0] == most]
    for hint in ("grasptarget", "tcp", "tool", "ee", "hand"):
        named = [l for l in candidates if hint in l.lower()]
        if named:
            return max(named, key=lambda l: scores[l][1])
    return max(candidates, key=lambda l: scores[l][1])


def _body_poses(robot, frames) -> list:
    """(body, world pose (4, 4)) of every collision body, for link frames (L, 4, 4)."""
    return [(b, frames[b.link_index] @ b.origin) for b in robot.collision_bodies]


def _transform(T, pts):
    return pts @ T[:3, :3].T + T[:3, 3]


# =========================================================================== shape geometry


def _hull_2d(points):
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) < 3:
        return None
    try:
        hull = ConvexHull(pts)
    except QhullError:
        return None
    return pts[hull.vertices]


def _plane_section(shape, T):
    """(polygon (P, 2), cut) of a shape posed at T as seen in the z = 0 plane: its cross-section
    when the plane cuts it (cut=True), else its outline projected onto the plane (cut=False)."""
    from scipy.spatial import ConvexHull, QhullError

    pts = _transform(T, np.vstack(shape.surface_polygons(sides=48)))
    z = pts[:, 2]
    if z.min() < 0 < z.max():
        try:
            hull = ConvexHull(pts)
        except QhullError:
            hull = None
        if hull is not None:
            cuts = []
            for tri in hull.simplices:
                for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
                    za, zb = z[a], z[b]
                    if (za < 0) != (zb < 0):
                        t = za / (za - zb)
                        cuts.append(pts[a, :2] + t * (pts[b, :2] - pts[a, :2]))
            poly = _hull_2d(np.array(cuts)) if len(cuts) >= 3 else None
            if poly is not None:
                return poly, True
    return _hull_2d(pts[:, :2]), False


def _shape_faces(shape, T, sides: int = 24) -> list:
    """Polygons (list of (k, 3) arrays) drawing a shape posed at T in the world."""
    return [_transform(T, polygon) for polygon in shape.surface_polygons(sides)]


# =========================================================================== the trajectory figure


def _snapshot_indices(count: int, shown: int) -> np.ndarray:
    return np.unique(np.round(np.linspace(0, count - 1, max(2, min(shown, count)))).astype(int))


def _colors(cm, count, lo=0.3, hi=1.0):
    return [cm(v) for v in np.linspace(lo, hi, count)]


def plot_trajectory(problem, positions, path=None, *, title: str | None = None, report=None,
                    snapshots: int = 6, resolution: float = 0.01, safety_margin: float | None = None,
                    view: tuple | None = None, overwrite: bool = False, times=None, velocities=None,
                    accelerations=None):
    """Draw a trajectory (M, n) of `problem`; save a PNG to `path` when given (`save_figure`:
    an existing file only with `overwrite`). Returns the Figure.

    times (M,) s (a timed trajectory, with velocities and accelerations (M, n) when known,
    else finite differences): the plots are against time, with the velocity and
    acceleration limits (`scopt.timing.dynamic_limits`) drawn as dashed lines.

    report: a `ValidationReport` of the trajectory (computed with `resolution` when None);
    snapshots: how many waypoints to draw the robot at; safety_margin: the dashed line of the
    clearance plot (default: the problem's planner option, else `PlannerOptions`' default);
    view: (elevation, azimuth) in degrees of the 3D view.
    """
    require_matplotlib()
    from matplotlib import colormaps
    from matplotlib.gridspec import GridSpec

    from .errors import ModelError
    from .options import PlannerOptions
    from .validate import check_resolution, interpolate, validate

    if view is not None and (len(view) != 2 or not np.all(np.isfinite(np.asarray(view, float)))):
        raise ModelError(f"view must be two finite angles (elevation, azimuth) in degrees, got {view}")
    if not 1 <= int(snapshots) <= 1000:
        raise ModelError(f"snapshots must be from 1 to 1000, got {snapshots}")
    resolution = check_resolution(resolution)
    robot = problem.robot
    q = np.asarray(positions, float)
    if report is None:
        report = validate(problem, q, resolution)
    if safety_margin is None:
        safety_margin = float(problem.options.get("safety_margin", PlannerOptions().safety_margin))
    planar = is_planar(robot)
    timed = times is not None
    fig = _new_figure((15, 10.5) if timed else (15, 8.5))
    gs = GridSpec(4 if timed else 3, 2, figure=fig, width_ratios=[1.35, 1.0], hspace=0.45 if timed else 0.38,
                  wspace=0.16, left=0.055, right=0.97, top=0.9, bottom=0.06)
    dense, dense_t = interpolate(q, max(resolution, 1e-4))
    ee = end_effector_link(robot)
    ee_path = robot.link_position(dense, ee)
    idx = _snapshot_indices(len(q), snapshots)
    cm = colormaps["Blues"]
    colors = _colors(cm, len(idx))
    if planar:
        ax = fig.add_subplot(gs[:, 0])
        _draw_planar(ax, problem, q, idx, colors, ee, ee_path)
    else:
        ax = fig.add_subplot(gs[:, 0], projection="3d")
        _draw_3d(ax, problem, q, idx, colors, ee, ee_path, view)

    names = [_short(n) for n in robot.joint_names]
    jcolors = _colors(colormaps["tab10"], max(len(names), 1), 0.0, 0.9) if len(names) <= 10 else \
        _colors(colormaps["viridis"], len(names), 0.0, 0.95)
    if timed:
        _timed_panels(fig, gs, problem, q, np.asarray(times, float), velocities, accelerations, report,
                      safety_margin, names, jcolors)
        return _finish(fig, problem, report, title, path, overwrite)
    k = np.arange(len(q))
    ax1 = fig.add_subplot(gs[0, 1])
    for j, name in enumerate(names):
        ax1.plot(k, q[:, j], color=jcolors[j], marker=".", ms=3, lw=1.2, label=name)
    ax1.set_title("joint positions")
    ax1.set_ylabel("rad (m for prismatic)")
    ax1.legend(fontsize=7, ncol=min(len(names), 4), loc="best", framealpha=0.6)
    ax1.grid(alpha=0.3)

    ax2 = fig.add_subplot(gs[1, 1], sharex=ax1)
    if len(q) > 1:
        v = np.diff(q, axis=0)
        for j in range(len(names)):
            ax2.step(k[:-1] + 0.5, v[:, j], where="mid", color=jcolors[j], lw=1.2)
    ax2.axhline(0, color="0.5", lw=0.6)
    ax2.set_title("joint velocities (finite differences)")
    ax2.set_ylabel("per waypoint")
    ax2.grid(alpha=0.3)

    ax3 = fig.add_subplot(gs[2, 1], sharex=ax1)
    clearance_mm = 1000 * np.asarray(report.clearance, float)
    ax3.plot(report.state_time, clearance_mm, color="tab:blue", lw=1.3, label="clearance")
    ax3.axhline(0, color="tab:red", lw=1.0, label="contact")
    if safety_margin and safety_margin > 0:
        ax3.axhline(1000 * safety_margin, color="tab:orange", lw=1.0, ls="--", label="safety margin")
    bad = clearance_mm <= 0
    if bad.any():
        ax3.fill_between(report.state_time, clearance_mm, 0, where=bad, color="tab:red", alpha=0.3)
    if report.first_collision is not None:
        ax3.axvline(report.first_collision["time"], color="tab:red", ls=":", lw=1)
    ax3.set_title("clearance along the path (dense check; shown up to 100 mm)")
    ax3.set_xlabel("waypoint")
    ax3.set_ylabel("mm")
    ax3.legend(fontsize=7, loc="best", framealpha=0.6)
    ax3.grid(alpha=0.3)
    ax3.set_xlim(0, max(len(q) - 1, 1))
    return _finish(fig, problem, report, title, path, overwrite)


def _finish(fig, problem, report, title, path, overwrite):
    verdict = report.summary()
    fig.suptitle(title or problem.name or "trajectory", fontsize=14, fontweight="bold", y=0.985)
    fig.text(0.5, 0.935, _clip(verdict, 170), ha="center", fontsize=9,
             color="darkgreen" if report.valid else "darkred")
    if path is not None:
        save_figure(fig, path, overwrite=overwrite)
    return fig


def _timed_panels(fig, gs, problem, q, t, velocities, accelerations, report, safety_margin, names, jcolors):
    """Positions, velocities, accelerations and clearance (mm) against time (s), limits dashed."""
    from .errors import TimingError
    from .timing import dynamic_limits

    try:
        limits = dynamic_limits(problem)
    except TimingError:
        limits = None
    qd = np.gradient(q, t, axis=0) if velocities is None else np.asarray(velocities, float)
    qdd = np.gradient(qd, t, axis=0) if accelerations is None else np.asarray(accelerations, float)
    panels = (("joint positions", "rad", q, None), ("joint velocities", "rad/s", qd, "velocity"),
              ("joint accelerations", "rad/s²", qdd, "acceleration"))
    ax0 = None
    for row, (name, unit, values, limit) in enumerate(panels):
        ax = fig.add_subplot(gs[row, 1], sharex=ax0)
        ax0 = ax0 or ax
        for j in range(len(names)):
            ax.plot(t, values[:, j], color=jcolors[j], lw=1.2, label=names[j])
            if limit is not None and limits is not None:
                lim = getattr(limits, limit)[j]
                ax.axhline(lim, color=jcolors[j], lw=0.8, ls="--", alpha=0.7)
                ax.axhline(-lim, color=jcolors[j], lw=0.8, ls="--", alpha=0.7)
        ax.set_title(name + (" (dashed: the limits)" if limit is not None and limits is not None else ""))
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        if row == 0:
            ax.legend(fontsize=7, ncol=min(len(names), 4), loc="best", framealpha=0.6)
    ax3 = fig.add_subplot(gs[3, 1], sharex=ax0)
    seconds = np.interp(report.state_time, np.arange(len(t)), t)
    clearance_mm = 1000 * np.asarray(report.clearance, float)
    ax3.plot(seconds, clearance_mm, color="tab:blue", lw=1.3, label="clearance")
    ax3.axhline(0, color="tab:red", lw=1.0, label="contact")
    if safety_margin and safety_margin > 0:
        ax3.axhline(1000 * safety_margin, color="tab:orange", lw=1.0, ls="--", label="safety margin")
    bad = clearance_mm <= 0
    if bad.any():
        ax3.fill_between(seconds, clearance_mm, 0, where=bad, color="tab:red", alpha=0.3)
    ax3.set_title("clearance along the path (dense check; shown up to 100 mm)")
    ax3.set_xlabel("time (s)")
    ax3.set_ylabel("mm")
    ax3.legend(fontsize=7, loc="best", framealpha=0.6)
    ax3.grid(alpha=0.3)
    ax3.set_xlim(t[0], max(t[-1], t[0] + 1e-6))


def save_figure(fig, path, *, overwrite: bool = False) -> None:
    """Save in the format the file name asks for (.png, .pdf, .svg, ...; PNG for any other name),
    atomically (`scopt.files`); an existing file is replaced only with `overwrite`."""
    from .files import write_figure

    write_figure(fig, path, overwrite=overwrite)


def _short(name: str) -> str:
    for prefix in ("panda_",):
        if name.startswith(prefix):
            return name[len(prefix):]
    return name


def _clip(text, n):
    return text if len(text) <= n else text[: n - 1] + "…"


def _draw_planar(ax, problem, q, idx, colors, ee, ee_path):
    from matplotlib.patches import Polygon

    robot, world = problem.robot, problem.world
    for o in world.obstacles:
        poly, cut = _plane_section(o.shape, o.pose)
        if poly is None:
            continue
        ax.add_patch(Polygon(poly, closed=True, facecolor="0.55" if cut else "0.85", edgecolor="0.25",
                             ls="-" if cut else "--", lw=1.0, alpha=0.9, zorder=1))
        centre = poly.mean(axis=0)
        ax.annotate(o.name, centre, ha="center", va="center", fontsize=8, color="white" if cut else "0.3", zorder=5)
    frames = robot.forward_kinematics(q[idx])
    checked = set(world.links)
    chain = _chain_links(robot, ee)
    above = _parent_joints(robot)
    revolute = all(above[l].type != "prismatic" for l in chain[1:])
    for s, (F, color) in enumerate(zip(frames, colors)):
        for body, T in _body_poses(robot, F):
            poly, cut = _plane_section(body.shape, T)
            if poly is None:
                continue
            ax.add_patch(Polygon(poly, closed=True, facecolor=color, edgecolor=color,
                                 alpha=0.55 if body.link in checked else 0.2, lw=0.8, zorder=2 + s / 100))
        if revolute:
            pts = np.array([F[robot.link_index(l)][:2, 3] for l in chain])
            ax.plot(pts[:, 0], pts[:, 1], "-", color=color, lw=1.0, zorder=3)
            ax.plot(pts[:-1, 0], pts[:-1, 1], "o", color=color, ms=4, mec="k", mew=0.4, zorder=3)
    ax.plot(ee_path[:, 0], ee_path[:, 1], "-", color="tab:orange", lw=1.6, label=f"{ee} path", zorder=4)
    ax.plot(*ee_path[0, :2], "o", color="tab:green", ms=8, mec="k", label="start", zorder=6)
    ax.plot(*ee_path[-1, :2], "*", color="tab:red", ms=13, mec="k", label="goal", zorder=6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{robot.name} in the plane z = 0: waypoints {', '.join(map(str, idx))} (light to dark)", fontsize=10)
    ax.legend(fontsize=8, loc="best", framealpha=0.7)


def _draw_3d(ax, problem, q, idx, colors, ee, ee_path, view):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    robot, world = problem.robot, problem.world
    points = [ee_path]
    # Drawn in order (obstacles, then the robot from light to dark, then the path on top):
    # matplotlib's depth sorting of many translucent polygons flickers between neighbours.
    ax.computed_zorder = False
    for o in world.obstacles:
        faces = _shape_faces(o.shape, o.pose)
        flat = o.shape.show_edges
        ax.add_collection3d(Poly3DCollection(faces, facecolor=(0.55, 0.55, 0.6, 0.18 if flat else 0.35),
                                             edgecolor=(0.3, 0.3, 0.35, 0.6 if flat else 0.12),
                                             linewidths=0.4 if flat else 0.2, zorder=1))
        points.append(np.vstack(faces))
    frames = robot.forward_kinematics(q[idx])
    checked = set(world.links)
    # bodies that do not move (the base) are drawn once, in grey
    moving = {b.link for b in robot.collision_bodies if b.link in checked
              and np.abs(frames[:, b.link_index] - frames[:1, b.link_index]).max() > 1e-9}
    static = []
    for body, T in _body_poses(robot, frames[0]):
        if body.link in checked and body.link not in moving:
            static += _shape_faces(body.shape, T, sides=12)
    if static:
        ax.add_collection3d(Poly3DCollection(static, facecolor=(0.35, 0.35, 0.4, 0.35), edgecolor=(0.2, 0.2, 0.2, 0.08),
                                             linewidths=0.2, zorder=2))
        points.append(np.vstack(static))
    for s, (F, color) in enumerate(zip(frames, colors)):
        end = s in (0, len(idx) - 1)
        faces = []
        for body, T in _body_poses(robot, F):
            if body.link in moving:
                faces += _shape_faces(body.shape, T, sides=12)
        if not faces:
            continue
        rgba = (*color[:3], 0.42 if end else 0.16)
        ax.add_collection3d(Poly3DCollection(faces, facecolor=rgba, edgecolor=(*color[:3], 0.05 if not end else 0.12),
                                             linewidths=0.2, zorder=3 + s))
        points.append(np.vstack(faces))
    top = 10 + len(idx)
    ax.plot(ee_path[:, 0], ee_path[:, 1], ee_path[:, 2], "-", color="tab:orange", lw=2.0, label=f"{ee} path",
            zorder=top)
    ax.plot(*ee_path[0], "o", color="tab:green", ms=7, mec="k", label="start", zorder=top + 1)
    ax.plot(*ee_path[-1], "*", color="tab:red", ms=12, mec="k", label="goal", zorder=top + 1)
    pts = np.vstack(points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    # frame the robot's workspace: obstacles far out (a large floor) should not shrink it
    centre = (lo + hi) / 2
    span = np.maximum(hi - lo, 0.2)
    ax.set_xlim(centre[0] - span[0] / 2, centre[0] + span[0] / 2)
    ax.set_ylim(centre[1] - span[1] / 2, centre[1] + span[1] / 2)
    ax.set_zlim(centre[2] - span[2] / 2, centre[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    elev, azim = view if view is not None else (22, -58)
    ax.view_init(elev=elev, azim=azim)
    ax.set_title(f"{robot.name}: collision bodies at waypoints {', '.join(map(str, idx))} (light to dark)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", framealpha=0.7)


# =========================================================================== benchmark figure


def plot_bench_times(rows, path=None, title: str = "planning time per optimizer / solver", *,
                     overwrite: bool = False):
    """Box plot of planning time per (optimizer, solver) from `scopt.bench` rows; saved to `path`
    when given (`save_figure`: an existing file only with `overwrite`).

    Successful runs are dots in the configuration's colour, failed runs red crosses.
    """
    require_matplotlib()
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["optimizer"], r["solver"]), []).append(r)
    fig = _new_figure((max(6.0, 1.6 * len(groups) + 3), 5.0))
    ax = fig.add_subplot(1, 1, 1)
    labels = [f"{o}\n{s}" if s != "-" else o for o, s in groups]
    data = [[r["planning_time_s"] for r in rs] for rs in groups.values()]
    if data:
        ax.boxplot(data, showfliers=False, widths=0.5)
        ax.set_xticks(range(1, len(labels) + 1), labels)
    rng = np.random.default_rng(0)
    for i, rs in enumerate(groups.values(), start=1):
        t = np.array([r["planning_time_s"] for r in rs])
        ok = np.array([bool(r["success"]) for r in rs])
        x = i + rng.uniform(-0.12, 0.12, len(rs))
        ax.plot(x[ok], t[ok], "o", color="tab:blue", ms=3.5, alpha=0.6)
        if (~ok).any():
            ax.plot(x[~ok], t[~ok], "x", color="tab:red", ms=5)
    if any(not r["success"] for r in rows):
        ax.plot([], [], "x", color="tab:red", label="failed run")
        ax.legend(fontsize=8)
    ax.set_yscale("log")
    from matplotlib.ticker import FormatStrFormatter

    ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
    ax.tick_params(axis="y", which="minor", labelsize=7)
    ax.set_ylabel("planning time (s, log scale)")
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, overwrite=overwrite)
    return fig
