"""``drumc receive --udp PORT -o FILE``: rebuild the controller file from ``drumc play``.

A kit's stream (every arm, on one clock) rebuilds every arm's file: ``-o DIR`` writes
``DIR/NAME.ARM.controller.txt`` as ``drumc build`` names them, ``-o FILE`` puts ``.ARM``
before FILE's suffix.
"""

from __future__ import annotations

import json
import os
import sys

from ..errors import DrumcError
from ..limits import flag


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "receive",
        help="receive a drumc play --udp stream and rebuild its controller file(s)",
        description="Listen on a UDP port for one drumc play --udp stream, rebuild its "
        "controller file (byte-identical to drumc build's NAME.controller.txt; a kit's "
        "stream: every arm's NAME.ARM.controller.txt) and report lost, damaged, repeated "
        "and late chunks. Stops at the end-of-stream frame (a kit: every arm's) or a "
        "timeout; files are written only when the stream arrived whole.",
        epilog="exit status: 0 whole stream written, 2 lost or damaged chunks, a stream cut "
        "short, a timeout or a port in use (nothing written).",
    )
    parser.add_argument("--udp", required=True, metavar="PORT", help="PORT or HOST:PORT to bind")
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="FILE|DIR",
        help="controller file, or a folder (an existing one, or a path ending in /) to "
        "write NAME.controller.txt, or a kit's NAME.ARM.controller.txt, into",
    )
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

    folder = receive.is_folder(args.output)
    writable_folder(args.output if folder else _folder(args.output))
    sock = receive.bind(args.udp)
    try:
        session = receive.collect_arms(sock, args.wait, args.timeout)
    finally:
        sock.close()
    if session.refused is not None:
        if args.json:
            print(json.dumps({"complete": False, "refused": session.refused}, sort_keys=True))
        raise DrumcError(f"stream refused, nothing written: {session.refused}")
    if session.kit:
        return _kit(args, session)
    got = session.single()
    if args.json:
        print(json.dumps(receive.report(got), sort_keys=True))
    else:
        print(receive.summary(got), file=sys.stderr if receive.problems(got) else sys.stdout)
    problems = receive.problems(got)
    output = args.output
    if problems:
        raise DrumcError(f"stream not whole, {output} not written: {'; '.join(problems)}")
    if folder:
        name = receive.file_name(str((got.hello or {}).get("name", "")))
        output = os.path.join(args.output, name + receive.CONTROLLER_SUFFIX)
    receive.write(got, output)
    if got.late_ms:
        print(
            f"drumc: warning: {len(got.late_ms)} chunk(s) arrived after they were due "
            f"(worst {max(got.late_ms):.1f} ms late)",
            file=sys.stderr,
        )
    # With --json, stdout holds the JSON alone.
    print(f"wrote {output}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _kit(args, session) -> int:
    """Every arm's file of a kit's stream, or none."""
    from ..live import receive

    problems = receive.kit_problems(session)
    if args.json:
        print(json.dumps(receive.kit_report(session), sort_keys=True))
    else:
        print(receive.kit_summary(session), file=sys.stderr if problems else sys.stdout)
    if problems:
        raise DrumcError(f"kit stream not whole, nothing written: {'; '.join(problems)}")
    paths = receive.write_arms(session, args.output)
    for name, got in receive.arm_receptions(session).items():
        if got.late_ms:
            print(
                f"drumc: warning: arm {name}: {len(got.late_ms)} chunk(s) arrived after they "
                f"were due (worst {max(got.late_ms):.1f} ms late)",
                file=sys.stderr,
            )
    shown = ", ".join(str(p) for p in paths)
    print(f"wrote {shown}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _folder(path: str) -> str:
    return os.path.dirname(os.path.abspath(path))
