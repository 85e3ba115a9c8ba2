"""The ``vismanip`` command line.

Each subcommand lives in :mod:`vismanip.commands` (``NAME``, ``HELP``, ``register``, ``run``).
``vismanip --help`` lists them; ``vismanip COMMAND --help`` explains every option with its unit.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import signal
import sys
import threading
from collections.abc import Iterator

from . import __version__

COMMANDS = (
    "catch", "bench", "scenarios", "speed", "estimate_throw", "throw_bound", "ball_detector_bench", "calibrate",
    "intercept", "blur_velocity", "blur_synthetic", "toss", "plan_toss", "stereo_plots", "stereo_points",
    "quadric_study", "grasp", "track_ball", "arm_server", "track_deformable", "aerial", "safety",
)


def available_commands() -> list[str]:
    """The subcommand modules that are installed (all of COMMANDS in a complete install)."""
    import importlib.util

    return [n for n in COMMANDS if importlib.util.find_spec(f"vismanip.commands.{n}") is not None]

DESCRIPTION = """\
vismanip: vision-guided manipulation of moving and unknown objects, with an embedded MuJoCo lab.

The main job is `vismanip catch`: a simulated catching campaign in which a Panda arm with a camera
in its hand catches thrown tennis balls. Skills see only camera images and joint states; the lab
simulates physics at 1 kHz, cameras with latency, noise and exposure blur, and the arm's real joint
limits. Results are printed as tables and written as JSON; videos and plots go to an output folder.
Units are SI (m, s, rad) unless an option's help says otherwise.
"""


def _load(name: str):
    return importlib.import_module(f"vismanip.commands.{name}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vismanip", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"vismanip {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-v info, -vv debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in available_commands():
        mod = _load(name)
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=(mod.__doc__ or mod.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.register(p)
        p.set_defaults(_run=mod.run)
    return parser


def _raise_interrupt(signum: int, frame) -> None:
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


@contextlib.contextmanager
def _sigterm_stops_like_ctrl_c() -> Iterator[None]:
    """SIGTERM (a batch system's or ``kill``'s stop) raises KeyboardInterrupt, as Ctrl-C does, so
    that a command stops the same clean way: a campaign stops its worker processes (rather than
    leave them running as orphans), keeps its finished trials and says how to resume."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0
    try:
        with _sigterm_stops_like_ctrl_c():
            return int(args._run(args) or 0)
    except (ValueError, TypeError) as exc:  # bad input: a clear message, no traceback
        if args.verbose:
            raise
        print(f"vismanip {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
