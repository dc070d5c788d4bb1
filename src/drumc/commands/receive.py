"""``drumc receive --udp PORT -o FILE``: rebuild the controller file from ``drumc play``."""

from __future__ import annotations

import json
import sys

from ..errors import DrumcError
from ..limits import flag


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "receive",
        help="receive a drumc play --udp stream and rebuild its controller file",
        description="Listen on a UDP port for one drumc play --udp stream, rebuild its "
        "controller file (byte-identical to drumc build's NAME.controller.txt) and report "
        "lost, damaged, repeated and late chunks. Stops at the end-of-stream frame or a "
        "timeout; FILE is written only when the stream arrived whole.",
        epilog="exit status: 0 whole stream written, 2 lost or damaged chunks, a stream cut "
        "short, a timeout or a port in use (nothing written).",
    )
    parser.add_argument("--udp", required=True, metavar="PORT", help="PORT or HOST:PORT to bind")
    parser.add_argument("-o", "--output", required=True, metavar="FILE", help="controller file")
    parser.add_argument(
        "--wait",
        type=flag(float, 0.01, 86_400, "s"),
        default=60.0,
        metavar="S",
        help="give up if no frame arrives within S seconds (default 60)",
    )
    parser.add_argument(
        "--timeout",
        type=flag(float, 0.01, 3600, "s"),
        default=2.0,
        metavar="S",
        help="give up after S seconds without a frame once the stream has begun (default 2)",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(run=run)


def run(args) -> int:
    from ..live import receive
    from ..outputs import writable_folder

    writable_folder(_folder(args.output))
    sock = receive.bind(args.udp)
    try:
        got = receive.collect(sock, args.wait, args.timeout)
    finally:
        sock.close()
    if args.json:
        print(json.dumps(receive.report(got), sort_keys=True))
    else:
        print(receive.summary(got), file=sys.stderr if receive.problems(got) else sys.stdout)
    problems = receive.problems(got)
    if problems:
        raise DrumcError(f"stream not whole, {args.output} not written: {'; '.join(problems)}")
    receive.write(got, args.output)
    if got.late_ms:
        print(
            f"drumc: warning: {len(got.late_ms)} chunk(s) arrived after they were due "
            f"(worst {max(got.late_ms):.1f} ms late)",
            file=sys.stderr,
        )
    # With --json, stdout holds the JSON alone.
    print(f"wrote {args.output}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _folder(path: str) -> str:
    import os

    return os.path.dirname(os.path.abspath(path))
