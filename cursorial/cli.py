"""The ``cursorial`` console script.

Each subcommand lives in its own module under :mod:`cursorial.commands` and exposes
``register(subparsers)``; the module list below is the whole registry, and every module in it must
exist (a missing one fails the import, loudly). Errors the stack raises on
purpose (:class:`robots.errors.CursorialError`) become one line on stderr and exit code 2.
"""

from __future__ import annotations

import os

# Before numpy or mujoco are imported: headless rendering works without a display (EGL), and the
# 1 kHz loop's small matrices must not wake BLAS/OpenMP thread pools (p99 latency grows 10x with
# them, and OpenMP reductions inside ProxSuite make closed-loop runs differ bit for bit run to run).
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import sys  # noqa: E402

from robots.errors import CursorialError  # noqa: E402

#: subcommand modules, in the order ``cursorial --help`` lists them
COMMAND_MODULES = (
    "robots",
    "template",
    "gait",
    "library",
    "transition",
    "sim",
    "stress",
    "compare",
    "demo",
    "bench",
    "cache",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one clear line, no usage dump wall
        self.exit(2, f"cursorial: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cursorial",
        description="Quadruped running: spring-mass templates, periodic full-body gaits, 1 kHz WBC in MuJoCo.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:  # a listed module that is missing is a bug: let the import fail
        importlib.import_module(f"cursorial.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except CursorialError as exc:
        print(f"cursorial: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cursorial: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
