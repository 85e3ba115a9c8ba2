"""``vismanip arm-server``: the lab's world and arm as a process of its own, behind the UDP link.

Example::

    vismanip arm-server --scenario standard --udp-port 47000 --control-port 47001

prints one JSON line with the addresses it listens on ({"control": [host, port], "udp": [host,
port], "signed": ..., "realtime": ...}) and serves trials to a skill process until stopped (Ctrl-C)
or, with ``--once``, until its first client leaves. ``vismanip bench SCENARIO --link udp`` starts
one itself; run it by hand to drive the lab's arm from your own skill process.

Two channels (see :mod:`vismanip.bench.arm_server`): the **link** (UDP, msgpack, sequence numbers,
staleness limit, optional HMAC-SHA256; ``--host`` may face a network) carries arm states and joint
commands; the **lab channel** (authenticated loopback TCP) carries the rendered camera frames, the
skill's context, the person's clicks and the trials' bookkeeping, as the camera driver and the
configuration on a real vision computer would. The key of both comes from ``--key-file`` or the
environment variable VISMANIP_LINK_KEY (hex); without either a random key is drawn and printed in
the JSON line. Both bind to 127.0.0.1 unless ``--host`` says otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import sys
from pathlib import Path

from ..bench.scenario import load_scenario, scenario_names
from ._common import (
    add_calibration_option,
    add_object_options,
    scenario_with_objects,
    with_calibration,
)
from ._text import finish_help

NAME = "arm-server"
HELP = "run the lab's world and arm as a separate process, driven over the UDP link"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, metavar="NAME",
                        help=f"a shipped scenario ({', '.join(scenario_names())}) or the path of a scenario TOML file")
    parser.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                        help="address to bind to (default 127.0.0.1, loopback only; use with --key-file and --sign when "
                        "the link faces a network)")
    parser.add_argument("--udp-port", type=int, default=0, metavar="PORT", help="UDP port of the link (default: a free one)")
    parser.add_argument("--control-port", type=int, default=0, metavar="PORT",
                        help="TCP port of the lab channel (default: a free one)")
    parser.add_argument("--key-file", metavar="PATH", default=None,
                        help="file holding the shared key (at least 16 bytes; default: $VISMANIP_LINK_KEY as hex, else random)")
    parser.add_argument("--sign", action="store_true", help="HMAC-SHA256 on every link packet; unsigned or forged packets are dropped")
    parser.add_argument("--realtime", action="store_true",
                        help="pace simulated time by the wall clock and count missed control periods (default: lock-step, "
                        "the server waits for each period's command)")
    parser.add_argument("--max-age-s", type=float, default=0.02, metavar="S",
                        help="staleness limit: a command answering a state older than this is not applied, the arm "
                        "holds (default 0.02 s)")
    parser.add_argument("--once", action="store_true", help="exit when the first client leaves")
    add_calibration_option(parser)
    add_object_options(parser)
    finish_help(parser, __doc__)


def _key(args: argparse.Namespace) -> tuple[bytes, bool]:
    if args.key_file:
        key = Path(args.key_file).read_bytes().strip()
        if len(key) < 16:
            raise ValueError(f"--key-file: expected a key of at least 16 bytes, {args.key_file!r} holds {len(key)}")
        return key, False
    if os.environ.get("VISMANIP_LINK_KEY"):
        try:
            key = bytes.fromhex(os.environ["VISMANIP_LINK_KEY"])
        except ValueError:
            raise ValueError("VISMANIP_LINK_KEY: expected a hex string") from None
        if len(key) < 16:
            raise ValueError(f"VISMANIP_LINK_KEY: expected at least 16 bytes (32 hex digits), got {len(key)}")
        return key, False
    return secrets.token_bytes(32), True


def run(args: argparse.Namespace) -> int:
    from ..bench.arm_server import ArmServer

    if not args.max_age_s > 0.0:
        raise ValueError(f"--max-age-s: expected > 0 s, got {args.max_age_s!r}")
    scenario = with_calibration(scenario_with_objects(load_scenario(args.scenario), args), args)
    key, drawn = _key(args)
    server = ArmServer(scenario, key, host=args.host, control_port=args.control_port, udp_port=args.udp_port,
                       sign=args.sign, realtime=args.realtime, max_age_s=args.max_age_s)
    announce = server.addresses | ({"key_hex": key.hex()} if drawn else {})
    print(json.dumps(announce), flush=True)
    try:
        server.serve(once=args.once)
    except KeyboardInterrupt:
        print("arm-server: stopped", file=sys.stderr)
    finally:
        server.close()
    return 0
