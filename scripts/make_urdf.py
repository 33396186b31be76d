#!/usr/bin/env python3
"""Generate the bundled URDFs of the reference rail arm (``urdf/*.urdf``).

Usage:
    python scripts/make_urdf.py           # (re)write urdf/rail_arm.urdf, urdf/rail_arm_paper.urdf
    python scripts/make_urdf.py --check   # exit 1 if the shipped files differ from the generated
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from railflex.urdf_writer import BUNDLED_URDFS, rail_arm_urdf

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check",
        action="store_true",
        help="compare the shipped files with the generated text, write nothing",
    )
    parser.add_argument("--out", type=Path, default=URDF_DIR, help="output folder (default urdf/)")
    args = parser.parse_args(argv)
    stale = []
    for filename, paper in BUNDLED_URDFS.items():
        text = rail_arm_urdf(paper=paper)
        path = args.out / filename
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path)
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        for path in stale:
            print(
                f"{path} differs from what scripts/make_urdf.py generates; "
                "run `python scripts/make_urdf.py` and commit the result",
                file=sys.stderr,
            )
        return 1
    if args.check:
        print("bundled URDFs are up to date")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
