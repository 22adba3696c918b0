"""Progress of ``pointshape batch``: plain lines off a terminal, a rich bar on one."""

from __future__ import annotations

import io

from rich.console import Console

from pointshape.cli.batch import _PlainProgress, _RichProgress

OK = {"run": "a-1", "status": "ok", "error": "", "seconds": 1.25}
BAD = {"run": "b-2", "status": "error", "error": "b.txt: empty file", "seconds": 0.01}


def test_plain_lines_count_and_errors(capsys):
    p = _PlainProgress()
    p.start(3, 1, "http://127.0.0.1:8787/status")
    p.update(OK)
    p.update(BAD)
    p.close()
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "batch: 3 sessions, 1 complete (skipped), 2 to run"
    assert err[1] == "dashboard: http://127.0.0.1:8787/status"
    assert err[2:] == ["[2/3] ok a-1 1.25 s", "[3/3] error b-2 0.01 s: b.txt: empty file"]
    assert p.failed == 1


def test_rich_bar_counts_failures_and_prints_errors():
    p = _RichProgress()
    buf = io.StringIO()
    p.console = Console(file=buf, force_terminal=True, width=120)
    p.bar.console.file = buf  # the bar draws on the same console
    p.start(2, 0, None)
    p.update(OK)
    p.update(BAD)
    p.close()
    text = buf.getvalue()
    assert "2/2" in text and "1 failed" in text and "ETA" in text
    assert "b-2: b.txt: empty file" in text
