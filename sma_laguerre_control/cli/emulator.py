"""
The device emulator: a simulated rig behind a pseudo-terminal, speaking the serial protocol.

``emulator --rig single_wire --link /tmp/sma_tty`` creates a pty, prints its path, makes the
symlink --link to it, and runs as a board would (docs/protocol.md) until SIGINT or SIGTERM
(exit 0). The host (the plant node's serial backend, or hardware.link.DeviceLink) opens the
pty or the symlink. ``--mode lockstep`` is a test mode that no board has: the next tick only
once the host has answered the last sample, so a run does not depend on the machine's timing.

Faults: ``--corrupt RATE`` (bytes sent replaced at that rate), ``--reset-after N`` (a device
reset after N samples), ``--pull-after N`` (the pty closed after N samples: a pulled cable;
the emulator then exits 0), ``--sensor stuck|low|high`` from ``--sensor-after N`` samples on,
``--protocol-version V`` (a device of another protocol version).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import signal
import sys
import threading
from types import FrameType

from . import common as cli
from ..hardware.emulator import DeviceConfig, Emulator, MODES, SENSOR_FAULTS
from ..scenario.files import ScenarioError


def count(text: str) -> int:
    """Return an integer >= 0 (an argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'{text!r} is < 0')
    return value


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='emulator', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rig', default='single_wire', metavar='NAME_OR_FILE',
                        help='a rig in sim/rigs (single_wire, antagonistic) or a rig file')
    parser.add_argument('--link', default=None, metavar='PATH',
                        help='make a symlink to the pty here (replacing an older symlink)')
    parser.add_argument('--mode', choices=MODES, default='realtime',
                        help='realtime (a board) or lockstep (tests) (default: %(default)s)')
    parser.add_argument('--rate', type=count, default=1000, metavar='HZ',
                        help='sample rate (default: %(default)s)')
    parser.add_argument('--seed', type=count, default=0, help='sensor noise seed')
    parser.add_argument('--corrupt', type=cli.non_negative, default=0.0, metavar='RATE',
                        help='share of the bytes sent that are corrupted (0..1)')
    parser.add_argument('--reset-after', type=count, default=None, metavar='N',
                        help='reset the device after N samples')
    parser.add_argument('--pull-after', type=count, default=None, metavar='N',
                        help='close the pty after N samples (a pulled cable), then exit')
    parser.add_argument('--sensor', choices=SENSOR_FAULTS, default=None,
                        help='a position sensor fault')
    parser.add_argument('--sensor-after', type=count, default=0, metavar='N',
                        help='the sensor fault starts after N samples (default: 0)')
    parser.add_argument('--protocol-version', type=count, default=None, metavar='V',
                        help='speak another protocol version (to test a host refusing it)')
    parser.add_argument('--catch-up', action='store_true',
                        help='realtime: send the samples of the periods a busy host made this '
                             'emulator miss, late, instead of skipping them (lost samples)')
    args = parser.parse_args(argv)
    if not 1 <= args.rate <= 0xFFFF:
        parser.error(f'argument --rate: {args.rate} is not in 1..65535')
    if args.corrupt > 1.0:
        parser.error(f'argument --corrupt: {args.corrupt:g} is not in 0..1')
    if args.protocol_version is not None and args.protocol_version > 0xFF:
        parser.error(f'argument --protocol-version: {args.protocol_version} is not a u8')
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the emulator until SIGINT/SIGTERM; 2 (one line on stderr) for bad input."""
    try:
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('emulator', error)
    # The firmware's defaults: 8 s of high power (HIGH_POWER_MS) at the rate.
    config = DeviceConfig(sample_rate_hz=args.rate, high_power_periods=min(0xFFFF, 8 * args.rate),
                          version=(DeviceConfig.version if args.protocol_version is None
                                   else args.protocol_version))
    try:
        rig = cli.load_rig(args.rig)
        emulator = Emulator(str(rig.path), args.mode, link=args.link, seed=args.seed,
                            config=config, catch_up=args.catch_up)
    except ScenarioError as error:
        return cli.fail('emulator', error)
    except OSError as error:
        return cli.fail('emulator', f'--link {args.link}: {cli.os_error(error)}')
    if args.corrupt:
        emulator.corrupt(args.corrupt)
    if args.reset_after is not None:
        emulator.at(args.reset_after, emulator.reset)
    if args.pull_after is not None:
        emulator.at(args.pull_after, emulator.pull_cable)
    if args.sensor is not None:
        fault = args.sensor
        emulator.at(args.sensor_after, lambda: emulator.sensor_fault(fault))
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    cal = emulator.calibration
    print(f'emulator: rig {rig.name} ({rig.path}), {args.mode}, {args.rate} Hz, '
          f'{emulator.config.channels} channel(s); pty {emulator.path}'
          + (f' (link {args.link})' if args.link else '')
          + f'; calibration: {cal.m_per_count:g} m per count from {cal.offset_m:g} m, '
          f'{cal.volts_per_count:g} V and {cal.amps_per_count:g} A per count, supply '
          f'{cal.supply_voltage:g} V', flush=True)
    print(emulator.path, flush=True)
    emulator.start()
    while not stop.is_set() and not emulator.closed:
        stop.wait(0.2)
    emulator.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main())
