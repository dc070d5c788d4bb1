"""``drumc tune SCORE``: per-stroke PID gains (thesis 7.1).  Placeholder until written."""


def register(subparsers) -> None:
    parser = subparsers.add_parser("tune", help="find PID gains per stroke for a score")
    parser.set_defaults(run=lambda args: 0)
