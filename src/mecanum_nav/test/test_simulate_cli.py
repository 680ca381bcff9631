"""The simulate tool's progress line: rewritten in place ('\\r') on a terminal, also when it writes
to the default stream (stderr, issue 9 item 7), one line per 10 % otherwise; a real pty stands
for the terminal."""
import io
import os
import sys
from types import SimpleNamespace

from mecanum_nav.offline.families import family_parameters, generate_scenario
from mecanum_nav.offline.campaign import scenario_yaml
from mecanum_nav.offline.simulate_cli import Progress, run

RESULT = SimpleNamespace(solve_time=0.001, success=True, status='ok')
POSE = (0.0, 0.0, 0.0)


def _read_all(fd):
    chunks = []
    os.set_blocking(fd, False)
    while True:
        try:
            chunk = os.read(fd, 4096)
        except BlockingIOError:
            break
        if not chunk:
            break
        chunks.append(chunk)
    return b''.join(chunks).decode()


def test_progress_rewrites_one_line_on_the_default_stderr_when_it_is_a_terminal(monkeypatch):
    master, slave = os.openpty()
    terminal = os.fdopen(slave, 'w')
    try:
        monkeypatch.setattr(sys, 'stderr', terminal)
        progress = Progress('[case]')  # stream None: the default, sys.stderr
        assert progress.tty
        progress(0.0, 10.0, RESULT, POSE)
        progress(10.0, 10.0, RESULT, POSE)
        text = _read_all(master)
    finally:
        terminal.close()
        os.close(master)
    assert text.count('\r[case]') == 2 and '100%' in text
    assert '\n' not in text.replace('\r\n', '')  # no new line until done()


def test_progress_prints_a_line_every_ten_percent_when_not_a_terminal():
    stream = io.StringIO()
    progress = Progress('[case]', stream=stream)
    assert not progress.tty
    for step in range(101):
        progress(step / 10.0, 10.0, RESULT, POSE)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11 and '\r' not in stream.getvalue()


def test_simulate_replays_a_generated_campaign_file_given_by_path(tmp_path, capsys):
    path = tmp_path / 'pincer_0000.yaml'
    path.write_text(scenario_yaml(generate_scenario(
        'pincer', 0, family_parameters('pincer', {'count': 1, 'duration_s': 20.0}), 1)))
    out = tmp_path / 'replay'
    assert run([str(path), '--controller', 'mpc-dcbf', '--out', str(out), '--quiet']) == 0
    assert '"reached": true' in capsys.readouterr().out
    assert (out / 'metrics.json').exists() and (out / 'path.png').exists()
