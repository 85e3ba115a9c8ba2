"""A minimal arm side of the vismanip link: what you write for your own arm controller.

Every control period: read the joints, publish them, wait a little for the skill's answer, and
apply it only if it is fresh; otherwise brake. Replace :class:`ToyArm` with your driver (its
``read`` returns joint positions and velocities, its ``velocity`` sends a joint-velocity command,
its ``brake`` stops the arm) and run it on the arm's computer::

    python examples/arm_side.py --skill-host 192.168.1.20 --skill-port 47010 --key-file cell.key

The skill computer runs its skill with a :class:`vismanip.link.SkillLink` (see the README,
"On a real robot"). The toy arm integrates the commanded velocities within its limits, so the
script also runs alone against a skill on this machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vismanip.link import ArmLink, CommandMessage, LinkCodec, LinkEndpoint
from vismanip.runtime import ArmState


class ToyArm:
    """Stands in for a real driver: joint velocities integrated within position and speed limits."""

    def __init__(self, q0: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, qd_max: np.ndarray) -> None:
        self.q, self.qd = np.array(q0, dtype=float), np.zeros(len(q0))
        self.q_min, self.q_max, self.qd_max = q_min, q_max, qd_max
        self.braked = 0  # periods spent braking because no fresh command came

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.qd.copy()

    def velocity(self, qd: np.ndarray, dt: float) -> None:
        self.qd = np.clip(qd, -self.qd_max, self.qd_max)  # never beyond the arm's limits
        self.q = np.clip(self.q + self.qd * dt, self.q_min, self.q_max)

    def brake(self, dt: float) -> None:
        self.braked += 1
        self.velocity(np.zeros_like(self.qd), dt)


def serve(arm: ToyArm, link: ArmLink, period_s: float, cycles: int) -> None:
    """The arm's control loop: ``cycles`` periods of ``period_s`` seconds on the wall clock."""
    link.new_session()
    t0 = time.monotonic()
    for k in range(cycles):
        t = time.monotonic() - t0
        q, qd = arm.read()
        state = link.publish(ArmState(t, q, qd), cycle=k)
        link.wait_command(state, timeout_s=0.5 * period_s)  # the answer to this state, if it comes in time
        cmd = link.admit(link.newest, t_now_s=time.monotonic() - t0)  # None: none, or too old
        if cmd is not None and cmd.qd is not None:
            arm.velocity(cmd.qd, period_s)
        else:
            arm.brake(period_s)  # hold: no fresh command
        time.sleep(max(0.0, t0 + (k + 1) * period_s - time.monotonic()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback)")
    ap.add_argument("--port", type=int, default=47000, help="UDP port of the arm side")
    ap.add_argument("--skill-host", default="127.0.0.1")
    ap.add_argument("--skill-port", type=int, default=47010)
    ap.add_argument("--key-file", default=None, help="shared HMAC key (at least 16 bytes); unsigned without it")
    ap.add_argument("--period-s", type=float, default=0.002)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    key = Path(args.key_file).read_bytes().strip() if args.key_file else None
    endpoint = LinkEndpoint(LinkCodec(key), CommandMessage, host=args.host, port=args.port,
                            peer=(args.skill_host, args.skill_port))
    n = 7
    arm = ToyArm(np.zeros(n), np.full(n, -2.8), np.full(n, 2.8), np.full(n, 2.0))
    serve(arm, ArmLink(endpoint), args.period_s, int(args.seconds / args.period_s))
    print(f"{arm.braked} periods braked; link: {endpoint.counters.as_dict()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
