"""The demo's progress line: its text, the time left, how it is shown, where it comes from."""

import io
import math
from types import SimpleNamespace

import pytest
from sma_laguerre_control.cli import demo


def test_the_time_left_from_the_samples_per_second():
    # 144 s left to simulate at 2500 samples/s of 1 ms: 2.5 simulated s per s, 57.6 s
    assert demo.time_left(96.0, 240.0, 2500.0, 1e-3) == pytest.approx(57.6)
    assert demo.time_left(240.0, 240.0, 2500.0, 1e-3) == 0.0
    assert demo.time_left(250.0, 240.0, 2500.0, 1e-3) == 0.0  # never negative
    assert demo.time_left(10.0, 240.0, 0.0, 1e-3) == math.inf  # no rate: no estimate


def test_the_line_says_what_is_known():
    assert (demo.progress_line(96.0, 240.0, 2510.0, 57.4)
            == '  simulated 96.0 of 240 s (40 %), 2510 samples/s, about 57 s left')
    # no rate yet: no samples/s, no time left
    assert demo.progress_line(0.7, 8.0, None, None) == '  simulated 0.7 of 8 s (9 %)'
    assert demo.progress_line(0.7, 8.0, math.nan, math.inf) == '  simulated 0.7 of 8 s (9 %)'
    # a rate but nothing left to estimate from
    assert (demo.progress_line(1.0, 8.0, 100.0, math.inf)
            == '  simulated 1.0 of 8 s (12 %), 100 samples/s')
    # an old report: the time left counts down from it, and the line says how old it is
    assert (demo.progress_line(96.0, 240.0, 2510.0, 57.4, age=12.0)
            == '  simulated 96.0 of 240 s (40 %), 2510 samples/s, about 45 s left; no report '
               'from the plant for 12 s')
    assert demo.progress_line(300.0, 240.0, None, None).startswith(
        '  simulated 300.0 of 240 s (100 %)')


def test_without_reports_the_line_says_why():
    line = demo.progress_line(None, 240.0, None, None, elapsed=12.2)
    assert line == '  running 12 s, no progress from the plant yet'
    line = demo.progress_line(None, 240.0, None, None, elapsed=3.0,
                              problem='cannot listen to /diagnostics: RCLError: boom')
    assert line == ('  running 3 s, no progress from the plant yet (cannot listen to '
                    '/diagnostics: RCLError: boom)')


def test_the_rate_is_that_of_the_last_window():
    progress = demo.Progress(240.0, window=10.0)
    assert progress.line(0.0, 0.0) == '  running 0 s, no progress from the plant yet'
    progress.add(0.0, 0, 0.0)
    assert progress.rate() is None
    assert progress.line(0.5, 0.5) == '  simulated 0.0 of 240 s (0 %)'
    for second in range(1, 21):  # 1000 samples/s for 20 s of wall time
        progress.add(float(second), 1000 * second, float(second))
    assert progress.rate() == pytest.approx(1000.0)
    for second in range(21, 41):  # then 3000 samples/s: after 10 s, the old rate is gone
        progress.add(float(second), 20000 + 3000 * (second - 20),
                     20.0 + 3.0 * (second - 20))
    assert progress.rate() == pytest.approx(3000.0)
    # 80 simulated s, 160 to go at 3 simulated s per s: 53 s, of which 2 have passed
    assert progress.line(42.0, 42.0) == ('  simulated 80.0 of 240 s (33 %), 3000 samples/s, '
                                         'about 51 s left')


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_pipe_gets_a_plain_line_every_ten_seconds():
    out = io.StringIO()
    printer = demo.ProgressPrinter(out, start=0.0)
    for tick in range(1, 61):  # 30 s of wall time, a line every 0.5 s
        printer.show(tick * 0.5, f'line at {tick * 0.5:.1f}')
    printer.end()
    assert out.getvalue() == 'line at 10.0\nline at 20.0\nline at 30.0\n'
    assert '\r' not in out.getvalue()


def test_a_terminal_gets_one_line_rewritten_in_place():
    out = Terminal()
    printer = demo.ProgressPrinter(out, start=0.0)
    printer.show(0.5, 'a longer line')
    printer.show(1.0, 'short')
    printer.end()
    printer.end()  # once: a second end prints nothing
    assert out.getvalue() == '\ra longer line\rshort        \n'


def status(name, **values):
    pairs = [SimpleNamespace(key=k.replace('_', ' '), value=v) for k, v in values.items()]
    return SimpleNamespace(name=name, values=pairs)


def test_the_plant_report_is_read_from_its_diagnostics():
    plant = status('plant', samples='96000', simulated_time_s='96', input_V='2.1')
    assert demo.plant_report([status('controller', samples='5'), plant]) == (96000, 96.0)
    assert demo.plant_report([status('controller', samples='5')]) is None
    assert demo.plant_report([status('plant', samples='x', simulated_time_s='1')]) is None
    assert demo.plant_report([status('plant', samples='10')]) is None
    assert demo.plant_report([]) is None


@pytest.mark.integration
@pytest.mark.ros
def test_reports_come_from_the_plant_over_dds():
    # A stand-in plant publishes its /diagnostics as the node does; the demo's listener on the
    # same domain hands over (samples, simulated s) and leaves the domain cleanly.
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from ros_probe import probe
    from sma_laguerre_control.nodes.qos import DIAGNOSTICS_QOS
    domain = 191
    received = []
    from sma_laguerre_control.nodes.progress import PlantReports
    reports = PlantReports(domain, lambda statuses: received.append(demo.plant_report(statuses)))
    try:
        with probe(domain) as (node, spin):
            publisher = node.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
            message = DiagnosticArray(status=[DiagnosticStatus(
                name='plant', values=[KeyValue(key='samples', value='1500'),
                                      KeyValue(key='simulated time s', value='1.5')])])
            for _ in range(100):
                publisher.publish(message)
                spin(0.05)
                reports.spin(0.05)
                if received:
                    break
    finally:
        reports.close()
        reports.close()
    assert received and received[0] == (1500, 1.5)
