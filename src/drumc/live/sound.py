"""``drumc play --audio``: the synthesized snare (a kit: every drum) on the sound device.

The audio is the ``NAME.wav`` that ``drumc build`` writes, rendered block by
block in a thread while it plays (memory does not grow with the piece) and
started so that its sample 0 leaves the device when the stream's sample 0 is
due: the device's reported output latency is subtracted.  A block not ready
in time is played as silence and counted (an underrun), never waited for.
"""

from __future__ import annotations

import queue
import threading
import time

import numpy as np

from ..errors import DrumcError
from ..stream import MotorStream
from .pacing import NS, Schedule

BLOCK_S = 0.1  # s of audio rendered at a time
AHEAD_BLOCKS = 20  # blocks rendered ahead of the device at most


def sounddevice():
    """The sounddevice module, with an output device; else a one-line error."""
    try:
        import sounddevice as sd
    except ImportError:
        raise DrumcError(
            "drumc play --audio needs sounddevice: pip install 'drumc[live]'"
        ) from None
    except OSError as error:  # the module is there but the PortAudio library is not
        raise DrumcError(
            f"drumc play --audio: {error} (install PortAudio, e.g. libportaudio2)"
        ) from None
    try:
        sd.query_devices(kind="output")
    except (sd.PortAudioError, ValueError) as error:
        raise DrumcError(f"drumc play --audio: no sound output device ({error})") from None
    return sd


class Player:
    """Plays ``blocks`` (float32 arrays, in order) from a callback, after ``lead`` zeros."""

    def __init__(self, sd, blocks, rate: int):
        self.sd, self.rate = sd, rate
        self.pending: queue.Queue = queue.Queue(AHEAD_BLOCKS)
        self.current = np.zeros(0, dtype=np.float32)
        self.lead = 0  # frames of silence still to play before the audio
        self.underruns = 0
        self.done = threading.Event()
        self.feeder = threading.Thread(target=self._feed, args=(blocks,), daemon=True)
        self.stop_feeding = threading.Event()
        self.device = sd.OutputStream(
            samplerate=rate,
            channels=1,
            dtype="float32",
            callback=self._callback,
            finished_callback=self.done.set,
        )

    def _feed(self, blocks) -> None:
        for block in blocks:
            while not self.stop_feeding.is_set():
                try:
                    self.pending.put(block, timeout=0.1)
                    break
                except queue.Full:
                    continue
        self.pending.put(None)

    def start(self, plan: Schedule) -> None:
        """Start the device so that audio sample 0 sounds when stream sample 0 is due."""
        self.feeder.start()
        while self.pending.empty() and self.feeder.is_alive():
            time.sleep(0.001)  # the first block ready, or the device would start on an underrun
        latency = float(getattr(self.device, "latency", 0.0) or 0.0)
        self.lead = max(
            0, round(((plan.due_ns(0) - time.monotonic_ns()) / NS - latency) * self.rate)
        )
        self.device.start()

    def _callback(self, outdata, frames, time_info, status) -> None:
        out = outdata[:, 0]
        filled = min(self.lead, frames)
        out[:filled] = 0.0
        self.lead -= filled
        while filled < frames:
            if not len(self.current):
                try:
                    block = self.pending.get_nowait()
                except queue.Empty:
                    self.underruns += 1
                    out[filled:] = 0.0
                    return
                if block is None:
                    out[filled:] = 0.0
                    raise self.sd.CallbackStop
                self.current = block
            n = min(frames - filled, len(self.current))
            out[filled : filled + n] = self.current[:n]
            self.current = self.current[n:]
            filled += n

    def wait(self) -> None:
        """Until the last block has been played (Ctrl-C stops at once)."""
        while not self.done.wait(0.05):
            pass

    def close(self) -> None:
        self.stop_feeding.set()
        self.device.abort()
        self.device.close()


def player(stream: MotorStream, options: dict) -> Player:
    """A Player of ``stream``'s snare audio (options as ``drumc build``'s audio flags)."""
    from ..render.audio import render_blocks, stream_onsets

    sd = sounddevice()
    rate = int(options.get("audio_rate", 44100))
    if options.get("kit") is not None:  # a kit: every drum in its own voice, as NAME.wav
        blocks = _kit_blocks(stream, options, max(1, round(BLOCK_S * rate)))
    else:
        times, speeds, duration = stream_onsets(stream, options)
        blocks = render_blocks(
            times,
            speeds,
            duration,
            sample_rate=rate,
            seed=options.get("seed", 0),
            snares=options.get("snares", True),
            sample=options.get("sample"),
            block_samples=max(1, round(BLOCK_S * rate)),
        )
    try:
        return Player(sd, blocks, rate)
    except sd.PortAudioError as error:
        raise DrumcError(f"drumc play --audio: cannot open the sound device ({error})") from None


def _kit_blocks(stream: MotorStream, options: dict, size: int):
    """The kit audio of ``stream`` (drumc.render.kit_audio) as consecutive blocks; the
    voices are built here, so a bad option fails before the device opens."""
    from ..render.kit_audio import kit_renderer

    render, total, _ = kit_renderer(stream, options, options["kit"])
    return (render(b0, min(b0 + size, total)) for b0 in range(0, total, size))
