"""Run benchmarks: ``python -m benchmarks [area ...]`` (all when none is named)."""

from __future__ import annotations

import argparse
import importlib
import sys
import time

from . import available


def main(argv: list[str] | None = None) -> int:
    names = available()
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("areas", nargs="*", metavar="AREA", help=f"benchmarks to run (default: all of {names})")
    args, rest = parser.parse_known_args(argv)
    unknown = sorted(set(args.areas) - set(names))
    if unknown:
        parser.error(f"unknown benchmark(s) {unknown}; choose from {names}")
    failed = []
    for name in args.areas or names:
        print(f"\n=== benchmark: {name} ===", flush=True)
        start = time.perf_counter()
        module = importlib.import_module(f"benchmarks.{name}")
        try:
            module.main(rest)
        except Exception as exc:  # a failing benchmark must not hide the others' numbers
            failed.append(name)
            print(f"benchmark {name} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        print(f"=== {name}: {time.perf_counter() - start:.1f} s ===", flush=True)
    if failed:
        print(f"failed benchmarks: {failed}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
