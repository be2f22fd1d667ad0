"""Motion-quality grid: solve a grid of targets, judge every strike, write a table and contact sheets.

The grid (``solvers.bench.quality_grid``) spans the decision's distance bands (out of reach, lunge, in
place, step back), the four zones (front, left, right, behind), target heights from knee to head, and both
strike types. Each case is solved as the Bake operator solves it (the head-first aimed strike with
footwork) and judged by ``solvers.quality.report``; ``solvers.bench.quality_sheets`` draws it.
Outputs, each written atomically into ``--out``:

- ``quality.md`` and ``quality.json``: every metric per case with pass/fail against its threshold;
- ``contact_sheet.png``: per case a top and a side view of the hand and head paths, the stick figure
  at the impact and faint at the strike's start and end, the target;
- ``profiles.png``: per case the hand and head speeds and the main joint angles over time.

    python scripts/quality.py [--out DIR] [--reduced] [--bands lunge ...] [--zones behind ...]
    blender -b -P scripts/quality.py -- [same arguments]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402
from flail_strike.solvers.bench.quality_grid import BANDS, ZONES, grid, run_grid, summary  # noqa: E402
from flail_strike.solvers.bench.quality_sheets import write_outputs  # noqa: E402


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="quality.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=_bootstrap.ROOT / "out" / "quality", help="output folder")
    parser.add_argument("--reduced", action="store_true", help="the small grid the tests run")
    parser.add_argument("--bands", nargs="+", choices=list(BANDS), help="only these decisions' cases (default: all)")
    parser.add_argument("--zones", nargs="+", choices=list(ZONES), help="only these zones' cases (default: all)")
    args = parser.parse_args(argv)
    cases = [
        c
        for c in grid(reduced=args.reduced)
        if (args.bands is None or c.band in args.bands) and (args.zones is None or c.zone in args.zones)
    ]
    if not cases:
        parser.error("no case of the grid has those bands and zones")
    results = run_grid(cases, log=sys.stdout)
    paths = write_outputs(results, args.out)
    s = summary(results)
    print(f"quality: {s['passed']}/{s['cases']} cases pass")
    for name in s["failed"]:
        print(f"  FAIL {name}")
    for p in paths.values():
        print(f"quality: wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main(_bootstrap.script_args()))
