"""`scopt acm URDF --out robot.srdf`: the link pairs that need no self-collision check, found by
sampling as MoveIt's setup assistant does, written as an SRDF's <disable_collisions>."""

from __future__ import annotations

import argparse
import time

from .common import EXIT_OK, check_output, integer, positive_int, write_output

HELP = "write an SRDF disabling the self-collision pairs found by sampling (adjacent, default, always, never)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("urdf", metavar="URDF", help="robot URDF (or a shipped robot's name)")
    parser.add_argument("--srdf", metavar="S.srdf", help="an SRDF to keep (groups, states, its disabled pairs) and add to")
    parser.add_argument("--samples", type=positive_int, default=None, metavar="N",
                        help="random states to sample (default 2000)")
    parser.add_argument("--seed", type=integer, default=0, help="seed of the random states (default 0)")
    parser.add_argument("--out", required=True, metavar="OUT.srdf", help="the SRDF to write")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out file")


def run(args) -> int:
    from ..acm import DEFAULT_SAMPLES, REASONS, compute_allowed_collisions, srdf_text
    from ..urdf import load_robot

    inputs = [args.urdf, args.srdf]
    out = check_output(args.out, args.force, "--out", inputs)
    samples = args.samples or DEFAULT_SAMPLES
    t0 = time.perf_counter()
    robot = load_robot(args.urdf, srdf=args.srdf)
    reasons = compute_allowed_collisions(robot, samples=samples, seed=args.seed)
    text = srdf_text(robot, reasons, base_srdf=args.srdf)
    write_output(out, text, args.force, "--out", inputs)
    links = robot.collision_links
    total = len(links) * (len(links) - 1) // 2
    counts = ", ".join(f"{sum(r == reason for r in reasons.values())} {reason}" for reason in REASONS)
    print(f"{robot.name}: {len(reasons)} of {total} link pairs disabled ({counts}) over {samples} random states "
          f"(seed {args.seed}) in {time.perf_counter() - t0:.1f} s; {total - len(reasons)} stay checked")
    print(f"wrote {out}")
    return EXIT_OK
