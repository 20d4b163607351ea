"""Serve a recording as a live event stream (dv-processing ``NetworkWriter``), a stand-in for a camera.

    python experiments/serve_recording.py REC --port 7777 &
    spiking-attitude estimate --checkpoint vision dv://127.0.0.1:7777 --out live.csv --duration 5

Waits for the first client, then sends the events in 1 ms batches paced in real time on the
recording's original clock, and exits when they are sent and the clients have left (or after
``--wait-s`` without a client, ``--linger-s`` with one).

Design choice: a process of its own, not a thread beside the reader: dv-processing's writer and reader
call back into Python from their I/O threads, and a destructor in one thread waiting for the other's
I/O thread, which waits for the GIL, deadlocks (seen here). Separate processes share no GIL.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", help="any format events.read knows")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=7777)
    parser.add_argument("--batch-ms", type=float, default=1.0)
    parser.add_argument("--as-fast-as-possible", action="store_true", help="no real-time pacing")
    parser.add_argument("--wait-s", type=float, default=60.0, help="how long to wait for a client")
    parser.add_argument("--linger-s", type=float, default=60.0, help="most time to wait for clients to leave")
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
    print(f"serving {args.recording} on dv://{replay.host}:{replay.port}", file=sys.stderr, flush=True)
    with replay:
        replay.wait(timeout=None)
    print(f"sent {replay.sent} events", file=sys.stderr, flush=True)
    # stay until the clients have read everything and left (a reader stops after its idle timeout)
    deadline = time.perf_counter() + args.linger_s
    while replay.writer.getClientCount() > 0 and time.perf_counter() < deadline:
        time.sleep(0.05)
    # dv-processing's NetworkWriter destructor waits for its I/O thread, which may be waiting for the
    # GIL to report the closed connection: leave without running destructors (everything is sent).
    os._exit(0)


if __name__ == "__main__":
    sys.exit(main())
