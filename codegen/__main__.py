"""``python -m vibrissa.codegen {generate,check} DIR``: write or verify generated/."""
from __future__ import annotations

import argparse
import sys

from .emit import differences, generate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vibrissa.codegen",
                                     description="Generate the closed loop's C code.")
    parser.add_argument("action", choices=["generate", "check"])
    parser.add_argument("directory", help="the generated/ folder")
    args = parser.parse_args(argv)
    if args.action == "generate":
        for path in generate(args.directory):
            print(f"wrote {path}")
        return 0
    diff = differences(args.directory)
    if diff:
        print(f"{args.directory} differs from what model/ and codegen/ generate now: "
              + ", ".join(diff) + ". Run `make generate`.", file=sys.stderr)
        return 1
    print(f"{args.directory} is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
