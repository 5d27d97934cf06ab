"""Copy the figures the docs discuss from a run's output folder into ``docs/figures/``.

Usage (``make figures`` runs the reproduction, the benchmark and the robustness sweep
into ``out/`` first)::

    python docs/make_figures.py out docs/figures

Each PNG is re-encoded with a palette (256 colours, the plots' few line colours
survive) so that it stays under :data:`MAX_BYTES`; a figure that cannot be brought under
it is an error, not a silently large file.  ``tests/test_docs_figures.py`` checks that
every image the pages embed exists and is within the limit.
"""

from __future__ import annotations

import argparse
import io
import shutil
import sys
from pathlib import Path

MAX_BYTES = 150_000

#: (source folder under OUT, file-name patterns, destination folder under docs/figures)
SELECTION = (
    ("reproduction", ("fig*.png",), "reproduction"),
    ("benchmark", ("depth_overlay_*.png", "bar_depth_iae_m_s.png", "bar_success.png",
                   "bar_rudder_total_variation_deg.png"), "benchmark"),
    ("robustness", ("robustness_*.png",), "robustness"),
    ("isolation_fig", ("depth_paper_isolation.png",), "robustness"),
)

#: Renamed on copy (the name the page embeds).
RENAME = {"depth_paper_isolation.png": "isolation_depths_paper.png"}


def isolation_figure(out: Path) -> None:
    """Episode 0 of the robustness sweep's ``isolation`` condition on ``paper``
    (depths per vehicle) into ``out/isolation_fig/`` (docs/robustness.md)."""
    from auv_coord_env.experiments import benchmark as bm
    from auv_coord_env.experiments import robustness as rb

    base = bm.resolve_scenario("paper")
    cond = next(c for c in rb.conditions(base.config) if c.label == "isolation")
    sc = bm.BenchmarkScenario("paper|isolation", base.config.replace(**cond.keys),
                              seed_key="paper")
    target = out / "isolation_fig"
    shutil.rmtree(target, ignore_errors=True)  # a derived folder: flown anew
    bm.run_benchmark("smc,smc-bl,pid", [sc], episodes=1, seed=0, out=target)


def compress(data: bytes) -> bytes:
    """The PNG ``data`` with a 256-colour palette if that is smaller (Pillow)."""
    from PIL import Image

    img = Image.open(io.BytesIO(data)).convert("RGB")
    buf = io.BytesIO()
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(buf, "PNG", optimize=True)
    return min(data, buf.getvalue(), key=len)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="the run's output folder (make's OUT)")
    ap.add_argument("dest", type=Path, help="docs/figures")
    ap.add_argument("--isolation", action="store_true",
                    help="first fly the isolation figure's episode into OUT/isolation_fig")
    args = ap.parse_args(argv)
    if args.isolation:
        isolation_figure(args.out)
    copied, missing = 0, []
    for src, patterns, dst in SELECTION:
        for pattern in patterns:
            files = sorted((args.out / src).glob(pattern))
            if not files:
                missing.append(f"{src}/{pattern}")
            for f in files:
                data = compress(f.read_bytes())
                if len(data) > MAX_BYTES:
                    print(f"error: {f} is {len(data)} bytes after compression "
                          f"(limit {MAX_BYTES})", file=sys.stderr)
                    return 1
                target = args.dest / dst / RENAME.get(f.name, f.name)
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
                copied += 1
    print(f"copied {copied} figures to {args.dest}")
    if missing:
        print("note: nothing matched " + ", ".join(missing), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
