"""The firmware: it builds for the ATmega328P and fits, and its C passes the shared vectors."""

from pathlib import Path
import re
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.integration
"""Runs avr-gcc and the host compiler (seconds; not in make check)."""

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / 'firmware'
VECTORS = FIRMWARE / 'test_vectors.txt'

FLASH = 32 * 1024
"""The ATmega328P's flash, bytes ..."""
BOOTLOADER = 2 * 1024
"""... less the largest bootloader of the boards (an old Nano's; the Uno's Optiboot: 512)."""
RAM = 2 * 1024
STACK = 512
"""RAM left to the stack at least: the deepest call (a frame encoded in send) takes < 200."""

needs_avr = pytest.mark.skipif(
    not all(shutil.which(tool) for tool in ('avr-gcc', 'avr-objcopy', 'avr-size', 'make')),
    reason='the AVR toolchain is not installed (apt-get install gcc-avr avr-libc; .ci/run '
           'installs it)')
needs_gcc = pytest.mark.skipif(not (shutil.which('gcc') and shutil.which('make')),
                               reason='no host C compiler (gcc) or make')


def make(build, *arguments):
    """Run make in firmware/ with its outputs in build; return the completed process."""
    return subprocess.run(['make', '-C', str(FIRMWARE), f'BUILD={build}', *arguments],
                          capture_output=True, text=True, timeout=120)


def sizes(elf):
    """Return (flash, static RAM) of an ELF, bytes: text + data, and data + bss."""
    output = subprocess.run(['avr-size', '--format=berkeley', str(elf)], capture_output=True,
                            text=True, check=True).stdout
    text, data, bss = (int(v) for v in output.splitlines()[1].split()[:3])
    return text + data, data + bss


@needs_avr
@pytest.mark.parametrize('channels', [1, 2])
def test_the_firmware_builds_into_a_hex_that_fits_the_atmega328p(
        tmp_path, channels, record_property):
    completed = make(tmp_path, f'CHANNELS={channels}', 'EXTRA_CFLAGS=-Werror')
    assert completed.returncode == 0, completed.stdout + completed.stderr
    hex_file = tmp_path / 'sma_firmware.hex'
    records = hex_file.read_text().split()
    assert all(re.fullmatch(r':[0-9A-F]+', r) for r in records)
    assert records[-1] == ':00000001FF'  # Intel hex, end of file
    flash, ram = sizes(tmp_path / 'sma_firmware.elf')
    record_property('flash_bytes', flash)
    record_property('ram_bytes', ram)
    print(f'firmware, {channels} channel(s): flash {flash} B of {FLASH} '
          f'({flash / FLASH:.1%}), static RAM {ram} B of {RAM} ({ram / RAM:.1%})')
    assert flash <= FLASH - BOOTLOADER
    assert ram <= RAM - STACK
    assert 'Program:' in completed.stdout  # the Makefile reports the sizes (avr-size)


@needs_avr
def test_the_firmware_refuses_build_options_it_cannot_keep(tmp_path):
    for option in ('CHANNELS=3', 'SAMPLE_RATE_HZ=300', 'HIGH_POWER_MS=100000'):
        completed = make(tmp_path / option.split('=')[0], option)
        assert completed.returncode != 0, option
        assert '#error' in completed.stderr, option


@needs_gcc
def test_the_c_protocol_and_device_rules_pass_on_the_host(tmp_path):
    completed = make(tmp_path, 'check')
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert re.search(r'^\d+ vectors passed$', completed.stdout, re.MULTILINE)
    assert re.search(r'^\d+ checks passed$', completed.stdout, re.MULTILINE)
    vectors = sum(1 for line in VECTORS.read_text().splitlines()
                  if line.strip() and not line.startswith('#'))
    assert f'{vectors} vectors passed' in completed.stdout


@needs_gcc
def test_the_c_vector_check_fails_on_a_wrong_vector(tmp_path):
    assert make(tmp_path, f'{tmp_path}/host_vectors').returncode == 0
    for wrong in ('crc16 31-39 29b2', 'cobs 00 0102', 'frame hello version=1 0501011f3f00',
                  'refuse crc 05112200', 'stream garbage,ok:hello 0501011f3e00', 'nonsense'):
        tampered = tmp_path / 'vectors.txt'
        tampered.write_text(VECTORS.read_text() + wrong + '\n')
        completed = subprocess.run([str(tmp_path / 'host_vectors'), str(tampered)],
                                   capture_output=True, text=True, timeout=60)
        assert completed.returncode == 1, wrong
        assert f'vectors.txt:{len(VECTORS.read_text().splitlines()) + 1}:' in (
            completed.stderr), wrong
