"""Live streaming benchmark: send jitter and loss of ``drumc play --udp`` on loopback.

    .venv/bin/python bench/live.py [--score scores/alive.drum] [--seconds 30] [--chunk 20]

Compiles the first ``--seconds`` of the score, starts ``drumc receive`` in a
separate process on a loopback port, sends the stream at 1 kHz in
``--chunk`` ms chunks in real time, and prints each figure against its
target: p99 send jitter <= 1 ms, nothing lost, and the received controller
file byte-identical to the one ``drumc build --only controller`` writes.
Figures are printed, never asserted (a shared machine's load shows in them).
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALIVE = ROOT / "scores" / "alive.drum"
TARGET_P99_MS = 1.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_bound(port: int, timeout: float = 30.0) -> None:
    """Until something is bound to UDP ``port`` (the receiver is up)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return
        time.sleep(0.05)
    raise SystemExit("the receiver did not start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--score", type=Path, default=ALIVE)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--chunk", type=float, default=20.0, help="ms")
    parser.add_argument("--lookahead", type=float, default=100.0, help="ms")
    parser.add_argument("--no-realtime", dest="realtime", action="store_false")
    args = parser.parse_args()

    from drumc.commands.play import chunk_samples
    from drumc.live.pacing import schedule
    from drumc.live.send import Sender, UdpSink, element_of
    from drumc.render.controller import write_controller_text
    from drumc.slicing import compile_slice, parse_position

    stream = compile_slice(args.score, None, parse_position(f"{args.seconds}s")).stream
    chunk = chunk_samples(args.chunk, stream.rate, element_of(stream))
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        received, built = Path(tmp) / "received.txt", Path(tmp) / "built.txt"
        receiver = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "drumc.cli",
                "receive",
                "--udp",
                f"127.0.0.1:{port}",
                "-o",
                str(received),
                "--json",
                "--wait",
                "60",
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        wait_bound(port)
        sink = UdpSink(f"127.0.0.1:{port}")
        plan = schedule(stream.rate, args.lookahead / 1000)
        report = Sender(stream, [sink], plan, chunk, args.realtime).run({"name": stream.name})
        sink.close()
        out, _ = receiver.communicate(timeout=60)
        got = json.loads(out)
        write_controller_text(stream, built)
        identical = received.exists() and received.read_bytes() == built.read_bytes()

    j = report.jitter
    print(
        f"stream: {stream.name}, {stream.duration:.1f} s at {stream.rate} Hz, "
        f"{report.frames} chunks of {chunk} samples, look-ahead {args.lookahead:g} ms, "
        f"real-time priority requested: {args.realtime}"
    )
    ok = "ok" if j.p99 * 1e3 <= TARGET_P99_MS else "MISSED"
    print(f"p99 send jitter: {j.p99 * 1e3:.3f} ms (target <= {TARGET_P99_MS:g} ms) {ok}")
    print(f"    p50 {j.p50 * 1e3:.3f} ms, max {j.worst * 1e3:.3f} ms over {j.sends} sends")
    lost = got["lost"] + got["damaged"]
    verdict = "ok" if not lost else "MISSED"
    print(f"lost or damaged chunks: {lost} of {report.frames} (target 0) {verdict}")
    print(
        f"late chunks at the receiver: {got['late']} (least slack {got['least_slack_ms']:.1f} ms)"
    )
    print(f"received file byte-identical to the controller file: {identical} (target True)")


if __name__ == "__main__":
    main()
