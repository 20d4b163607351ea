"""Serve a recording as a live event stream (dv-processing ``NetworkWriter``), a stand-in for a camera.

    python experiments/serve_recording.py REC --port 7777 &
    spiking-attitude estimate --checkpoint vision dv://127.0.0.1:7777 --out live.csv --duration 5

Waits for the first client, then sends the events in 1 ms batches paced in real time on the
recording's original clock, and exits when they are sent (or after ``--wait-s`` without a client).
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", help="any format events.read knows")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=7777)
    parser.add_argument("--batch-ms", type=float, default=1.0)
    parser.add_argument("--as-fast-as-possible", action="store_true", help="no real-time pacing")
    parser.add_argument("--wait-s", type=float, default=60.0, help="how long to wait for a client")
    args = parser.parse_args(argv)
    from spiking_attitude.control.sources import NetworkReplay

    replay = NetworkReplay(
        args.recording,
        host=args.host,
        port=args.port,
        batch_us=round(args.batch_ms * 1000),
        realtime=not args.as_fast_as_possible,
        wait_client_s=args.wait_s,
    )
    print(f"serving {args.recording} on dv://{replay.host}:{replay.port}", file=sys.stderr)
    with replay:
        replay.wait(timeout=None)
    print(f"sent {replay.sent} events", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
