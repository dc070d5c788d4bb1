"""``--osc HOST:PORT``: the stream as OSC bundles (python-osc, the ``live`` extra).

Every frame is one bundle time-tagged with the Unix time its first sample is
due (an OSC time tag, NTP format), holding one message:

- ``/drumc/hello s``: the HELLO frame's JSON (the manifest's values);
- ``/drumc/chunk i i i i...``: sequence number, first sample index, rate,
  then the motor commands as int32 (``d`` doubles for a controller that
  takes float commands);
- ``/drumc/end s``: the END frame's JSON.

A receiver that honours time tags (SuperCollider, Max with CNMAT's tools)
schedules each chunk itself; the look-ahead is its slack.

A kit's arms (``arms`` set to their names, in the order of their indices) each have
their own addresses, ``/drumc/ARM/hello``, ``/drumc/ARM/chunk``, ``/drumc/ARM/end``
(``/drumc/R/chunk``), with the same arguments; every frame is still one bundle,
time-tagged with its due time, so the chunks of every arm due at one instant carry
the same time tag.
"""

from __future__ import annotations

import json

from ..errors import DrumcError
from .framing import KIND_DATA, KIND_END, KIND_HELLO, Frame
from .pacing import NS
from .send import UdpSocket

ADDRESSES = {KIND_HELLO: "/drumc/hello", KIND_DATA: "/drumc/chunk", KIND_END: "/drumc/end"}


def address(kind: int, arm: str = "") -> str:
    """The OSC address of a frame of ``kind``: ``/drumc/chunk``, or ``/drumc/ARM/chunk``."""
    return ADDRESSES[kind] if not arm else ADDRESSES[kind].replace("/drumc/", f"/drumc/{arm}/")


def _osc():
    try:
        from pythonosc import osc_bundle_builder, osc_message_builder
    except ImportError:
        raise DrumcError("drumc play --osc needs python-osc: pip install 'drumc[live]'") from None
    return osc_bundle_builder, osc_message_builder


class OscSink(UdpSocket):
    def __init__(self, address: str):
        self.bundles, self.messages = _osc()
        super().__init__(address, "--osc")
        self.arms: tuple[str, ...] = ()  # a kit's arm names, by index: per-arm addresses

    def encode(self, frame: Frame) -> bytes:
        assert self.arms or frame.arm == 0, "a kit's frames need the arms' names"
        arm = self.arms[frame.arm] if self.arms else ""
        message = self.messages.OscMessageBuilder(address(frame.kind, arm))
        if frame.kind == KIND_DATA:
            assert frame.samples is not None
            for value in (frame.sequence, frame.first, frame.rate):
                message.add_arg(int(value), "i")
            kind = "i" if frame.samples.dtype.kind == "i" else "d"
            for value in frame.samples.tolist():
                message.add_arg(value, kind)
        else:
            message.add_arg(json.dumps(frame.info, sort_keys=True), "s")
        bundle = self.bundles.OscBundleBuilder(frame.start_ns / NS)
        bundle.add_content(message.build())
        return bundle.build().dgram
