"""Plan the lesson's planar 2R arm and save a picture of the result.

    python examples/plan_2r.py [OUT.png]        (default: ./plan_2r.png, in the current folder)

Loads scenes/lesson_2r.yaml (two 0.7 m links, the end effector kept 5 cm clear of a disc),
plans with the defaults of the scene, prints the outcome and draws the arm at several
waypoints, its tool path, the joint trajectories and the clearance. Needs matplotlib
(pip install 'scopt[plot]').
"""

import sys
from pathlib import Path

import scopt
from scopt.scenes import load_scene
from scopt.viz import plot_trajectory

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def main(out: str = "plan_2r.png") -> int:
    problem = load_scene(SCENES / "lesson_2r.yaml")
    result = scopt.plan(problem)
    m = result.metrics
    print(f"{problem.name}: {result.status}, {m['iterations']} iterations, {m['planning_time_s']:.2f} s")
    print(f"  {result.validation.summary()}")
    plot_trajectory(problem, result.positions, out, report=result.validation, overwrite=True)  # a fresh picture each run
    print(f"wrote {out}")
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
