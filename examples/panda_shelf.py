"""Plan the Panda into the middle level of a shelf and save the trajectory as JSON.

    python examples/panda_shelf.py [OUT.json]   (default: ./panda_shelf_traj.json, in the current folder)

The JSON is the Result layout ({"joint_names", "positions", "success", "status", "metrics"});
check it again with `scopt check scenes/panda_shelf.yaml OUT.json`, draw it with
`scopt show scenes/panda_shelf.yaml OUT.json`.
"""

import sys
from pathlib import Path

import scopt
from scopt.scenes import load_scene

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def main(out: str = "panda_shelf_traj.json") -> int:
    problem = load_scene(SCENES / "panda_shelf.yaml")
    result = scopt.plan(problem, solver="osqp")
    m = result.metrics
    print(f"{problem.name}: {result.status}, success={result.success}")
    print(f"  {m['iterations']} iterations, {m['qp_solves']} QP solves, {m['planning_time_s']:.2f} s "
          f"(QP solving {m['timings']['qp_solve_s']:.2f} s, collision queries {m['timings']['collision_s']:.2f} s)")
    print(f"  min clearance {m['min_distance_m'] * 1000:.1f} mm ({m['min_distance_pair']}), "
          f"smoothness cost {m['smoothness_cost']:.4g}, initialization: {m['initialization']}")
    result.to_json(out, overwrite=True)  # the file named on the command line
    print(f"wrote {out} ({len(result.positions)} waypoints x {len(result.joint_names)} joints)")
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
