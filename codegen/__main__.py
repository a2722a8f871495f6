"""``python -m vibrissa.codegen {generate,check} DIR``: write or verify generated/."""
from __future__ import annotations

import argparse
import sys

from pathlib import Path

from . import docs
from .emit import differences, generate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vibrissa.codegen",
                                     description="Generate the closed loop's C code.")
    parser.add_argument("action", choices=["generate", "check"])
    parser.add_argument("directory", help="the generated/ folder")
    parser.add_argument("--docs", metavar="DIR", help="also the generated tables of DIR/hybrid.md, DIR/metrics.md")
    args = parser.parse_args(argv)
    if args.action == "generate":
        for path in generate(args.directory):
            print(f"wrote {path}")
        for path in docs.update(args.docs) if args.docs else []:
            print(f"updated {path}")
        return 0
    diff = differences(args.directory)
    diff += [str(Path(args.docs) / name) for name in docs.stale(args.docs)] if args.docs else []
    if diff:
        print(f"{args.directory} differs from what model/ and codegen/ generate now: "
              + ", ".join(diff) + ". Run `make generate`.", file=sys.stderr)
        return 1
    print(f"{args.directory} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
