"""`python -m deploy.health NAME`: the containers' health check. Exits 0 when service NAME holds
its liveliness token on the bus (the token a service declares once it is configured and
active, and that vanishes with its session), 1 when it does not; for the router, when a
session to it opens. The endpoint, and with BENCHTALK_TLS / BENCHTALK_ACCESS the identity,
come from the environment as for every session (this one is the `client` identity)."""

from __future__ import annotations

import argparse
import sys

from shared.bus import CLIENT_USER, BusError, cell, endpoint, zenoh_config
from shared.messages import cell_key, liveliness_key

ROUTER = "router"


def alive(name: str, connect: str, timeout_s: float) -> tuple[bool, str]:
    import zenoh

    try:
        conf = zenoh_config(connect=(connect,), user=CLIENT_USER)
    except BusError as exc:
        return False, str(exc)
    try:
        session = zenoh.open(conf)
    except zenoh.ZError as exc:
        return False, f"cannot reach the router at {connect}: {exc}"
    try:
        if name == ROUTER:
            return True, f"router answers at {connect}"
        key = cell_key(liveliness_key(name), cell())  # in this container's cell (BENCHTALK_CELL)
        replies = session.liveliness().get(key, timeout=timeout_s)
        for reply in replies:
            if reply.ok is not None:
                return True, f"{name} holds {reply.ok.key_expr}"
        return False, f"{name} holds no liveliness token ({key})"
    finally:
        session.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.health", description=__doc__)
    p.add_argument("name", help="a service of deploy/stack.yaml, or router")
    p.add_argument("--connect", default=None, help=f"router endpoint (default {endpoint()})")
    p.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the token")
    args = p.parse_args(argv)
    ok, why = alive(args.name, args.connect or endpoint(), args.timeout)
    print(why)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
