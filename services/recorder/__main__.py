import argparse
import sys
from pathlib import Path

from shared.service import add_bus_args, run_service, setup_logging


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m services.recorder", description="Record every message on the bus to MCAP."
    )
    parser.add_argument("--out", type=Path, required=True, help="the .mcap file to write")
    parser.add_argument(
        "--scene",
        type=Path,
        default=None,
        help="the scene the stack runs: kept in the recording, so a replay "
        "check can rebuild the cell",
    )
    parser.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE",
        help="the cell's arm (a robot file): kept in the recording for the replay check",
    )
    parser.add_argument(
        "--paced",
        action="store_true",
        help="say in the metadata that the run was at a person's pace (benchtalk demo "
        "--paced: the voice at a microphone's pace, the sim on the wall clock)",
    )
    parser.add_argument(
        "--images",
        action="store_true",
        help="record the RGB-D camera's frames too (about 2.9 MB each)",
    )
    add_bus_args(parser)
    args = parser.parse_args(argv)
    setup_logging(args.log_level)
    from services.recorder.node import PACED_METADATA, RecorderNode, scene_metadata

    try:
        metadata = scene_metadata(args.scene, args.robot) if args.scene else None
        if args.paced:
            metadata = {**(metadata or {}), **PACED_METADATA}
    except OSError as exc:
        print(f"cannot read the scene {args.scene}: {exc.strerror}", file=sys.stderr)
        return 2
    return run_service(
        "recorder",
        lambda bus: RecorderNode(bus, args.out, metadata, images=args.images),
        args.connect,
    )


if __name__ == "__main__":
    sys.exit(main())
