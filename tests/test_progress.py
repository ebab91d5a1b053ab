"""engine.cli.progress (issue 13, item 6): a live bar on a terminal, a few plain lines in a log."""

import fcntl
import io
import os
import pty
import select
import struct
import subprocess
import sys
import termios
from pathlib import Path

from engine.cli.progress import ProgressBar, plain_message

ROOT = Path(__file__).resolve().parents[1]


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_log_mode_first_line_after_a_second_then_every_five_seconds():
    clock, out = Clock(), io.StringIO()
    bar = ProgressBar("trace", stream=out, tty=False, clock=clock)
    for t in [0.2, 0.9, 1.05, 1.5, 3.0, 6.0, 6.1, 11.0, 11.2, 16.04]:
        clock.t = t
        bar(t / 20.0, f"saturation: {int(1000 * t)} lines")
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines == [
        "trace: 5% (saturation, 1,050 lines)",
        "trace: 30% (saturation, 6,100 lines)",
        "trace: 55% (saturation, 11,200 lines)",
    ]
    assert "\r" not in out.getvalue()


def test_messages():
    assert plain_message("saturation: 12345 lines") == "saturation, 12,345 lines"
    assert plain_message("done: 3 lines, 40 points") == "done: 3 lines, 40 points"


def test_short_runs_print_nothing():
    out = io.StringIO()
    bar = ProgressBar(stream=out, tty=False)
    bar(0.5, "tracing: 3 lines")
    bar.close()
    assert out.getvalue() == ""


_CHILD = """
import sys, time
sys.path.insert(0, {root!r})
from engine.cli.progress import ProgressBar
bar = ProgressBar("trace", delay=0.1, interval=0.5)
t0 = time.monotonic()
k = 0
while time.monotonic() - t0 < 1.6:
    k += 1
    bar(min(1.0, (time.monotonic() - t0) / 1.6), f"saturation: {{k}} lines")
    time.sleep(0.01)
bar.close()
sys.stderr.write("finished\\n")
"""


def _child(stderr):
    return subprocess.Popen(
        [sys.executable, "-c", _CHILD.format(root=str(ROOT))], stdout=subprocess.DEVNULL, stderr=stderr
    )


def test_pipe_gets_a_few_plain_lines():
    p = _child(subprocess.PIPE)
    err = p.communicate(timeout=60)[1].decode()
    lines = err.splitlines()
    assert lines[-1] == "finished"
    reports = lines[:-1]
    assert 2 <= len(reports) <= 4, err  # 0.1 s, then every 0.5 s over 1.6 s
    assert all(r.startswith("trace: ") and r.endswith(" lines)") for r in reports), err
    assert "\r" not in err and "\x1b" not in err


def test_terminal_gets_a_live_bar():
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a 100-column terminal
    p = _child(slave)
    os.close(slave)
    chunks = []
    while True:
        r, _, _ = select.select([master], [], [], 30)
        if not r:
            break
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    p.wait(timeout=30)
    os.close(master)
    out = b"".join(chunks).decode(errors="replace")
    assert "finished" in out
    assert out.count("\r") > 5, out  # redrawn in place, many times
    assert "trace:" in out and "|" in out  # tqdm's bar


def test_cli_trace_into_a_log(tmp_path):
    """``trace`` with stderr in a file: plain lines only, at most one per 5 s (plus the first)."""
    import time

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    log = tmp_path / "log.txt"
    t0 = time.monotonic()
    with open(log, "w") as f:
        r = subprocess.run(
            [sys.executable, "-m", "engine", "trace", "eq13", "--size-scale", "0.4", "-o", str(tmp_path / "o.npz")],
            env=env,
            stderr=f,
            stdout=subprocess.DEVNULL,
            timeout=300,
        )
    wall = time.monotonic() - t0
    text = log.read_text()
    assert r.returncode == 0, text
    assert "\r" not in text and "\x1b" not in text
    reports = [ln for ln in text.splitlines() if ln.startswith("trace: ")]
    assert len(reports) <= wall / 5.0 + 2, text
    assert all(ln.endswith(")") and "%" in ln for ln in reports), text
