"""Live streaming: the controller stream sent in real time (``drumc play``) and the
reference receiver that rebuilds the controller file from it (``drumc receive``).

``framing`` is the wire format (docs/live.md), ``pacing`` the real-time clock,
``send`` the senders (UDP frames, OSC bundles) and the play loop,
``receive`` the receiver, ``sound`` the audio played on the sound device.
"""
