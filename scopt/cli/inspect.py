"""`scopt inspect SCENE`: the robot, its joints and limits, the obstacles, and whether start
and goal are valid and what they are closest to."""

from __future__ import annotations

import argparse

from .common import EXIT_INVALID, EXIT_OK, add_scene_arguments, bounded_int, fmt, load_problem, unit

HELP = "print a scene: robot, joints, obstacles, and whether start and goal are valid"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scene_arguments(parser)
    parser.add_argument("--pairs", type=bounded_int(1000), default=3, metavar="K", help="closest pairs to list per state (default 3)")


def state_lines(report) -> list:
    """Lines describing one configuration's `scopt.validate.StateReport`."""
    why = []
    if not report.within_limits:
        why.append("outside joint limits: " + "; ".join(f"{n} = {v:.4f} outside [{lo:.4f}, {hi:.4f}]"
                                                        for n, v, lo, hi in report.limit_violations))
    if not report.collision_free:
        why.append("in collision")
    lines = [f"{report.label}: {fmt(report.positions)}",
             f"  {'valid' if report.valid else 'INVALID'}" + ("" if report.valid else " (" + "; ".join(why) + ")")]
    if report.closest:
        lines.append(f"  clearance: {report.closest[0][1] * 1000:.1f} mm; closest pairs:")
        lines += [f"    {d * 1000:9.1f} mm  {name}" for name, d in report.closest]
    else:
        lines.append("  clearance: no collision pairs are checked")
    return lines


def collision_model_lines(robot, world) -> list:
    """Lines on the self-collision pairs, the pairs disabled without an SRDF, the static pairs
    and how each link's meshes became convex pieces."""
    link_pairs = {frozenset((robot.collision_bodies[a].link, robot.collision_bodies[b].link)) for a, b in world.self_pairs}
    out = [f"self-collision pairs checked: {len(link_pairs)} link pairs ({len(world.self_pairs)} body pairs)"]
    why = {"Default": "in collision at the default state", "Never": "proven never in collision"}
    for reason in ("Default", "Never"):
        pairs = [p for p, r in robot.auto_disabled.items() if r == reason]
        if pairs:
            out.append(f"self-collision pairs disabled without an SRDF ({len(pairs)}, {why[reason]}): "
                       + ", ".join(" - ".join(sorted(p)) for p in pairs))
    static = world.static_distances()
    if static:
        out.append(f"static pairs (links no planning joint moves; not optimized, not checked): {len(static)}; nearest: "
                   + ", ".join(f"{name} {d * 1000:.1f} mm" for name, d in static[:3]))
    from ..meshes import MAX_PROTRUSION, decomposition_enabled

    loose, decomposed = [], []
    for link, conversions in robot.mesh_conversions.items():
        for c in conversions:
            if c.method == "decomposition" or c.simplified:
                out.append(f"mesh of {link}: {c.describe()}")
            if c.method == "decomposition":
                decomposed.append(c)
            elif c.hull_protrusion > MAX_PROTRUSION:
                loose.append(f"{link} {c.hull_protrusion * 1000:.1f} mm")
    if decomposed:
        out.append(f"decomposed meshes: {len(decomposed)} ({sum(len(c.pieces) for c in decomposed)} convex pieces); "
                   f"at most {max(c.protrusion for c in decomposed) * 1000:.2f} mm outside their meshes; under-coverage "
                   f"(mesh surface outside every piece, where a shallow contact can be missed): max "
                   f"{max(c.coverage_gap for c in decomposed) * 1000:.1f} mm, p99 "
                   f"{max(c.coverage_p99 for c in decomposed) * 1000:.1f} mm")
    if loose:
        why = ("SCOPT_MESH_DECOMPOSITION is off" if not decomposition_enabled()
               else "CoACD found no pieces within 1 mm, or coacd/libigl are missing")
        out.append("convex hulls that stick out of their non-convex meshes (valid states near them may read as "
                   f"collisions; {why}): " + ", ".join(loose))
    return out


def run(args) -> int:
    from ..validate import endpoint_report

    problem = load_problem(args)
    robot, world = problem.robot, problem.world
    out = [f"problem: {problem.name}", f"source: {problem.source}", f"robot: {robot.name} ({robot.source})"]
    out.append(f"planning group: {robot.dof} joints")
    width = max(len(n) for n in ["joint", *robot.joint_names])
    out.append(f"  {'joint':<{width}}  {'type':<10}  {'lower':>9}  {'upper':>9}      {'velocity':>9}")
    for i, name in enumerate(robot.joint_names):
        u = unit(robot, name)
        out.append(f"  {name:<{width}}  {robot.joint(name).type:<10}  {robot.lower[i]:9.4f}  {robot.upper[i]:9.4f} {u:<4} "
                   f"{robot.velocity_limits[i]:9.4f} {u}/s")
    held = [(j.name, robot.fixed_positions.get(j.name, 0.0)) for j in robot.joints
            if j.movable and j.name not in robot.joint_names and j.mimic is None]
    out.append("fixed joints: " + (", ".join(f"{n} = {v:g}" for n, v in held) if held else "(none)"))
    out.append(f"collision links ({len(world.links)}): " + (", ".join(world.links) or "(none)"))
    out += collision_model_lines(robot, world)
    out.append(f"obstacles ({len(world.obstacles)}):")
    if world.obstacles:
        w = max(4, *(len(o.name) for o in world.obstacles))
        out.append(f"  {'name':<{w}}  {'type':<8}  {'dimensions (m)':<32}  position (m)")
        for o in world.obstacles:
            out.append(f"  {o.name:<{w}}  {o.shape.scene_type:<8}  {o.shape.describe():<32}  {fmt(o.pose[:3, 3], 3)}")
    if problem.options:
        out.append("planner options: " + ", ".join(f"{k}={v}" for k, v in problem.options.items()))
    reports = endpoint_report(problem, pairs=args.pairs)
    for report in reports:
        out += state_lines(report)
    ok = all(r.valid for r in reports)
    if problem.pose_goal is not None:
        from ..initialization import goal_configurations
        from ..options import resolve_options

        out.append(f"goal: {problem.pose_goal.describe()}")
        solutions = goal_configurations(problem, resolve_options(problem.options, {}))
        if solutions:
            out.append(f"  reachable: {len(solutions)} collision-free IK solution(s) inside the limits; nearest to the "
                       f"start: {fmt(solutions[0], 4)}")
        else:
            out.append("  INVALID: no collision-free IK solution inside the joint limits found")
            ok = False
    out.append("start and goal are valid" if ok else "start or goal is INVALID")
    print("\n".join(out))
    return EXIT_OK if ok else EXIT_INVALID
