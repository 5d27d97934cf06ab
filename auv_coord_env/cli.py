"""Command line: ``auv-coord <subcommand>`` (also ``python -m auv_coord_env``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auv-coord",
        description="Coordinated depth control of AUV fleets (Wang & Zhang 2018): "
        "reproduction, simulation, training and benchmarks.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rep = sub.add_parser(
        "reproduce",
        help="run the paper's Section 5 scenario (SMC and adaptive SMC) and write figures 4-9",
        description="Run Section 5 of the paper: 3 AUVs on the Figure 1 graph, SMC and "
        "adaptive SMC on the same uncertain plant. Writes fig4..fig9 PNGs and metrics.json.",
    )
    rep.add_argument("--out", required=True, help="output directory")
    rep.add_argument("--duration", type=_positive_float, default=300.0,
                     help="simulated time in seconds (default 300)")
    rep.add_argument("--dt", type=_positive_float, default=0.05,
                     help="control step in seconds (default 0.05; the boundary-layer variant "
                     "uses phi = k * dt)")
    rep.add_argument("--quiet", action="store_true", help="do not print the table")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "reproduce":
        from .experiments.reproduce import reproduce

        reproduce(args.out, duration=args.duration, dt=args.dt, quiet=args.quiet)
        return 0
    raise AssertionError(f"unhandled command {args.command}")  # argparse guarantees


if __name__ == "__main__":
    sys.exit(main())
