"""The ``softac`` command (also ``python -m softac``)."""
from __future__ import annotations

import argparse
import sys


def _grade(args) -> int:
    from softac import grading

    chapters = args.chapters or list(grading.CHAPTERS)
    results = []
    for chapter in chapters:
        if chapter not in grading.CHAPTERS:
            print(f"unknown chapter {chapter!r}; choose from {', '.join(grading.CHAPTERS)}", file=sys.stderr)
            return 2
        results += grading.grade(chapter, args.target)
    print(f"Grading {args.target}/ ...")
    print(grading.report(results))
    return 0 if all(r.status == grading.PASSED for r in results) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="softac", description="Soft Actor-Critic: the book's reference implementation.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("grade", help="grade your exercises (exercises/chNN_*.py) against the book's checks")
    p.add_argument("chapters", nargs="*", help="chapters to grade, e.g. ch01 (default: all)")
    p.add_argument("--target", default="exercises", help="folder holding chNN_*.py (default: exercises)")
    p.set_defaults(func=_grade)

    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
