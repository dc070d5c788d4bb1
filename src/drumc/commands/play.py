"""``drumc play FILE --udp HOST:PORT | --osc HOST:PORT | --audio``: the stream in real time.

Compiles the score (or the passage ``--from``/``--to`` pick), then sends the
controller stream in time-stamped chunks with a look-ahead (drumc.live.send)
and/or plays its synthesized audio on the sound device (drumc.live.sound).
Nothing is written to disk.  A kit score sends every arm's stream on one
clock (sample 0 of every arm due at the same instant), each arm's frames with
its index and its own HELLO, or only the stream of the arm ``--arm`` names,
exactly as a single stream (a kit of one arm: that arm); ``--audio`` plays the
whole kit's audio, every drum in its voice.
"""

from __future__ import annotations

import contextlib

from ..ensemble import KitCompilation
from ..errors import ParameterError
from ..limits import MAX_AUDIO_RATE, MAX_SEED, MIN_AUDIO_RATE, flag
from .check import add_slice_arguments, add_source_argument, compile_args, summary_line

CHUNK_MS = 20.0
LOOKAHEAD_MS = 100.0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "play",
        help="send the controller stream live over UDP or OSC, or play its audio",
        description="Compile FILE and send its controller stream in real time, in chunks "
        "time-stamped with when their first sample is due and sent a look-ahead early "
        "(framing: docs/live.md), and/or play its synthesized snare on the sound device. "
        "Ctrl-C stops at the next chunk and tells the receiver so.",
        epilog="exit status: 0 played, 2 source, parameter, safety or network errors, "
        "130 interrupted.",
    )
    add_source_argument(parser)
    add_slice_arguments(parser)
    parser.add_argument("--udp", metavar="HOST:PORT", help="send drumc frames to this address")
    parser.add_argument("--osc", metavar="HOST:PORT", help="send time-tagged OSC bundles here")
    parser.add_argument("--audio", action="store_true", help="play the audio on the sound device")
    parser.add_argument(
        "--arm",
        metavar="NAME",
        help="for a kit score: send only this arm's controller stream, as a single stream "
        "(default: every arm, on one clock; --audio plays the whole kit)",
    )
    parser.add_argument(
        "--chunk",
        type=flag(float, 1, 1000, "ms"),
        default=CHUNK_MS,
        metavar="MS",
        help=f"chunk length in ms (default {CHUNK_MS:g})",
    )
    parser.add_argument(
        "--lookahead",
        type=flag(float, 0, 10_000, "ms"),
        default=LOOKAHEAD_MS,
        metavar="MS",
        help=f"send each chunk this long before it is due (default {LOOKAHEAD_MS:g})",
    )
    parser.add_argument(
        "--no-realtime",
        dest="realtime",
        action="store_false",
        help="do not ask the OS to run the sending thread at real-time priority (SCHED_FIFO)",
    )
    parser.add_argument(
        "--audio-rate",
        type=flag(int, MIN_AUDIO_RATE, MAX_AUDIO_RATE, "Hz"),
        default=44100,
        metavar="HZ",
        help="audio sample rate (default 44100)",
    )
    parser.add_argument(
        "--seed", type=flag(int, 0, MAX_SEED), default=0, help="audio noise seed (default 0)"
    )
    parser.add_argument(
        "--no-snares", dest="snares", action="store_false", help="the drum with its snares off"
    )
    parser.set_defaults(run=run)


def chunk_samples(chunk_ms: float, rate: int, element: int) -> int:
    """Samples per chunk: ``chunk_ms`` at ``rate``, at least one, and one datagram's worth."""
    from ..live.framing import max_chunk_samples

    samples = max(1, round(chunk_ms * rate / 1000))
    if samples > max_chunk_samples(element):
        raise ParameterError(
            f"--chunk {chunk_ms:g} ms is {samples} samples at {rate} Hz, more than one UDP "
            f"datagram holds ({max_chunk_samples(element)})"
        )
    return samples


def run(args) -> int:
    if not (args.udp or args.osc or args.audio):
        raise ParameterError("nothing to play to: give --udp HOST:PORT, --osc HOST:PORT or --audio")
    from ..live.send import close_all

    with contextlib.ExitStack() as stack:
        # The addresses first: a typo fails at once, not after the compile.
        sinks = _sinks(args)
        stack.callback(close_all, sinks)
        compilation = compile_args(args)
        print(summary_line(compilation), flush=True)  # before the stream starts, even into a pipe
        report = _play(args, compilation, sinks, stack)
    if report is not None:
        print(report.summary())
        return 130 if report.interrupted else 0
    return 0


def _play(args, compilation, sinks: list, stack: contextlib.ExitStack):
    """Open the player, then send and play; the report, if anything was sent."""
    from ..live.pacing import schedule
    from ..live.send import element_of

    sent = _sent(args, compilation) if sinks else compilation
    streams = {n: a.stream for n, a in sent.items()} if isinstance(sent, dict) else None
    if streams is None:
        rate = sent.stream.rate
        chunk = chunk_samples(args.chunk, rate, element_of(sent.stream))
    else:
        rate = next(iter(streams.values())).rate
        chunks = {n: chunk_samples(args.chunk, s.rate, element_of(s)) for n, s in streams.items()}
    audio = _player(args, compilation)
    if audio is not None:
        stack.callback(audio.close)
    plan = schedule(rate, args.lookahead / 1000)
    if audio is not None:
        audio.start(plan)
    report = None
    if sinks:
        if streams is None:
            report = _send_one(args, sent, sinks, plan, chunk)
        else:
            report = _send_kit(args, sent, sinks, plan, chunks)
    if audio is not None and not (report and report.interrupted):
        audio.wait()
        if audio.underruns:
            print(f"drumc: warning: the audio ran dry {audio.underruns} time(s)")
    return report


def _send_one(args, sent, sinks: list, plan, chunk: int):
    """One stream, as arm index 0: a score's, or a kit's ``--arm``."""
    from ..live.send import Sender

    hello = _hello(sent, chunk, args.lookahead / 1000)
    return Sender(sent.stream, sinks, plan, chunk, args.realtime).run(hello)


def _send_kit(args, arms: dict, sinks: list, plan, chunks: dict[str, int]):
    """Every arm of a kit on ``plan``'s clock, arm ``i`` of ``arms`` as index ``i``."""
    from ..live.osc import OscSink
    from ..live.send import KitSender, kit_arms

    names = list(arms)
    lookahead = args.lookahead / 1000
    hellos = []
    for name, arm in arms.items():
        hello = _hello(arm, chunks[name], lookahead)
        hello["arm"], hello["arms"] = name, names
        hellos.append(hello)
    for sink in sinks:
        if isinstance(sink, OscSink):  # one OSC address per arm: /drumc/ARM/chunk
            sink.arms = tuple(names)
    streams = {name: arm.stream for name, arm in arms.items()}
    sender = KitSender(kit_arms(streams, plan, chunks), sinks, args.realtime)
    return sender.run(hellos)


def _sinks(args) -> list:
    from ..live.send import UdpSink

    sinks: list = []
    try:
        if args.udp:
            sinks.append(UdpSink(args.udp))
        if args.osc:
            from ..live.osc import OscSink

            sinks.append(OscSink(args.osc))
    except BaseException:
        for sink in sinks:
            sink.close()
        raise
    return sinks


def _sent(args, compilation):
    """What --udp/--osc send: the score's stream, the stream of a kit's ``--arm`` (or of a
    kit of one arm), or every arm of a kit (a dict: name → arm)."""
    from ..live.framing import MAX_ARMS

    if not isinstance(compilation, KitCompilation):
        if args.arm is not None:
            raise ParameterError(f"--arm {args.arm}: {args.file} plays one stick, not a kit")
        return compilation
    arms = compilation.arms
    if args.arm is None:
        if len(arms) == 1:
            return next(iter(arms.values()))
        if len(arms) > MAX_ARMS:
            raise ParameterError(
                f"{args.file} plays a kit of {len(arms)} arms; one stream holds at most "
                f"{MAX_ARMS}: give --arm NAME"
            )
        return dict(arms)
    if args.arm not in arms:
        raise ParameterError(
            f"no arm {args.arm!r}: {args.file} plays a kit of {len(arms)} arms "
            f"({', '.join(arms)}); give --arm one of them, or no --arm to send every arm"
        )
    return arms[args.arm]


def _player(args, compilation):
    if not args.audio:
        return None
    from ..live.sound import player

    options = {"audio_rate": args.audio_rate, "seed": args.seed, "snares": args.snares}
    if isinstance(compilation, KitCompilation):
        options["kit"] = compilation.program.kit
    return player(compilation.stream, options)


def _hello(compilation, chunk: int, lookahead_s: float) -> dict:
    """The HELLO frame's JSON: the build manifest's values, and the stream's pacing."""
    from ..live.framing import ELEMENT_INT
    from ..live.send import element_of
    from ..render.manifest import manifest

    stream = compilation.stream
    info = manifest(stream, {}, compilation.program.sources)
    del info["outputs"]
    element = "int32" if element_of(stream) == ELEMENT_INT else "float64"
    info["live"] = {"chunk": chunk, "lookahead_s": lookahead_s, "element": element}
    return info
