"""Regenerate the shipped URDFs, urdf/<name>.urdf, from snake_pin.SHIPPED_DESIGNS.

Usage::

    python tools/regenerate_urdf.py            # rewrite urdf/<name>.urdf in the repository
    python tools/regenerate_urdf.py --out DIR  # write them to DIR instead
    python tools/regenerate_urdf.py --check    # exit 1 if a shipped file is stale

tests/test_urdf.py fails when the shipped files drift from the generator.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import snake_pin

REPO_URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO_URDF_DIR, help="output folder")
    parser.add_argument(
        "--check", action="store_true", help="only compare, write nothing; exit 1 if stale"
    )
    args = parser.parse_args(argv)
    stale = []
    if not args.check:
        args.out.mkdir(parents=True, exist_ok=True)
    for name in sorted(snake_pin.SHIPPED_DESIGNS):
        design = snake_pin.get_design(name)
        path = args.out / f"{name}.urdf"
        if args.check:
            current = path.read_text(encoding="utf-8") if path.exists() else None
            if current != snake_pin.urdf_string(design):
                stale.append(path)
                print(f"stale: {path}")
        else:
            snake_pin.write_urdf(design, path)
            print(f"wrote {path}")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
