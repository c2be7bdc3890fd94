"""
The link to a real wire: what the host says to the board and what the board says back.

ROS-free, so that the plant node, the device emulator and the
tests share one implementation of the wire format.

``protocol``
    The serial line protocol of docs/protocol.md: COBS frames with a CRC-16, the HELLO,
    IDENTIFY, COMMAND and SAMPLE messages, a streaming ``FrameReader``, the sequence
    unwrapper and the clock mapping of samples to stamps. firmware/ holds the board's side.
``link``
    The host's side of the line, with pyserial: ``DeviceLink`` (open, poll, command,
    reconnect), ``Calibration`` (counts to SI units, volts to duties), ``LinkError``,
    ``LinkLost``.
``emulator``
    firmware/device.c's rules (``Device``) and a simulated rig behind a pty (``Emulator``,
    realtime or lockstep, with faults), what ``sma-emulator`` runs. It imports the plant and
    the scenario loaders, so it is not imported here: ``protocol`` and ``link`` stay light.
"""

from .link import Calibration, DeviceLink, LinkError, LinkLost, Reading

__all__ = ['Calibration', 'DeviceLink', 'LinkError', 'LinkLost', 'Reading']
