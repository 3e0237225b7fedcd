"""scopt against Tesseract's TrajOpt on the same MotionBenchMaker problems: same-machine ratios.

    python benchmarks/mbm.py --json scopt.json                      # scopt, defaults
    $PEER_PY ../shared/tools/peer-tesseract/tesseract_trajopt_mbm.py --problems all --out peer_out
    python benchmarks/peer_ratio.py --scopt scopt.json --peer peer_out [--data ../shared/data/mbm-dev]

Run the two beside each other (at the same time, one per core, or one after the other on a
quiet machine): a speed claim is a ratio from one run on one machine, not two figures from
two days. Each peer trajectory is judged by scopt's own dense check (`scopt.validate`, 0.01
rad, the true scene) besides the peer's success flag and its own Bullet post-check, so both
planners face the same certificate. Prints per scenario the valid counts and median times,
then overall: the ratio of the medians, the per-problem ratio (median, quartiles), and the
same on the problems the peer solved.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import scopt  # noqa: E402
from scopt.trajectory_io import load_trajectory  # noqa: E402


def peer_valid(meta: dict, trajectory_path: Path, problem) -> bool:
    """The peer's answer counts when it says success and scopt's dense check finds it valid
    (its trajectory file read as `scopt check` reads one, columns matched by joint name)."""
    if not meta.get("planner_success"):
        return False
    return bool(scopt.validate(problem, load_trajectory(trajectory_path, problem.robot.joint_names)).valid)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scopt", type=Path, required=True, help="benchmarks/mbm.py --json output")
    parser.add_argument("--peer", type=Path, required=True, help="the peer's --out folder")
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "mbm-dev")
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no MotionBenchMaker data at {args.data} (give --data)", file=sys.stderr)
        return 2
    try:
        ours = {(r["scenario"], r["problem"][-4:]): r for r in json.loads(args.scopt.read_text())["rows"]}
    except (OSError, ValueError, KeyError) as exc:
        print(f"{args.scopt}: not a benchmarks/mbm.py --json file ({exc})", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    rows = []
    for meta_path in sorted(args.peer.glob("*/*.meta.json")):
        meta = json.loads(meta_path.read_text())
        key = (meta["scenario"], meta["id"])
        if key not in ours:
            continue
        problem = scopt.load_scene(args.data / key[0] / f"scene{key[1]}.yaml",
                                   request=args.data / key[0] / f"request{key[1]}.yaml")
        rows.append({"scenario": key[0], "id": key[1], "peer_time": meta["time_s"],
                     "peer_valid": peer_valid(meta, meta_path.with_name(f"{meta['id']}.json"), problem),
                     "peer_says": bool(meta.get("planner_success")),
                     "time": ours[key]["planning_time_s"], "valid": bool(ours[key]["success"])})
    if not rows:
        print(f"no problem in both {args.scopt} and {args.peer}", file=sys.stderr)
        return 2
    print(f"{'scenario':24s} {'peer ok':>8s} {'peer med s':>10s} {'scopt ok':>9s} {'scopt med s':>11s} {'ratio':>7s}")
    for scenario in sorted({r["scenario"] for r in rows}):
        sel = [r for r in rows if r["scenario"] == scenario]
        tp, ts = np.median([r["peer_time"] for r in sel]), np.median([r["time"] for r in sel])
        print(f"{scenario:24s} {sum(r['peer_valid'] for r in sel):>4d}/{len(sel):<3d} {tp:10.3f} "
              f"{sum(r['valid'] for r in sel):>5d}/{len(sel):<3d} {ts:11.3f} {tp / ts:6.1f}x")
    tp, ts = np.array([r["peer_time"] for r in rows]), np.array([r["time"] for r in rows])
    ratio = tp / ts
    solved = np.array([r["peer_valid"] for r in rows])
    print(f"\n{len(rows)} problems: peer valid {solved.sum()} (it claimed success on "
          f"{sum(r['peer_says'] for r in rows)}), scopt valid {sum(r['valid'] for r in rows)}")
    print(f"median time: peer {np.median(tp):.3f} s, scopt {np.median(ts):.3f} s, ratio of the medians "
          f"{np.median(tp) / np.median(ts):.1f}x; p95 peer {np.percentile(tp, 95):.2f} s, scopt {np.percentile(ts, 95):.3f} s")
    print(f"per-problem ratio peer/scopt: median {np.median(ratio):.1f}x (quartiles {np.percentile(ratio, 25):.1f}, "
          f"{np.percentile(ratio, 75):.1f})")
    if solved.any():
        print(f"on the {solved.sum()} the peer solved: medians {np.median(tp[solved]):.3f} s and "
              f"{np.median(ts[solved]):.3f} s, per-problem ratio median {np.median(ratio[solved]):.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
