"""Progress: plain periodic lines when not a TTY, a rich bar when asked."""

import io

from lenssim.batch.progress import PlainProgress, make_progress


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_every_interval_and_at_the_end():
    s = io.StringIO()
    p = make_progress(10, 2, "auto", interval=0.0, stream=s)
    assert type(p) is PlainProgress
    p.advance()
    p.advance(ok=False)
    p.close()
    lines = s.getvalue().splitlines()
    assert lines[0].startswith("batch: 3/10 frames, ")
    assert lines[-1].startswith("batch: 4/10 frames (1 failed), ") and "frames/s, ETA" in lines[-1]


def test_quiet_when_the_interval_is_long():
    s = io.StringIO()
    p = make_progress(10, 0, "plain", interval=3600, stream=s)
    for _ in range(5):
        p.advance()
    assert s.getvalue() == ""
    p.close()
    assert s.getvalue().count("\n") == 1


def test_rich_bar_on_a_tty():
    s = FakeTTY()
    p = make_progress(4, 0, "auto", stream=s)
    assert type(p).__name__ == "RichProgress"
    for _ in range(4):
        p.advance()
    p.close()
    assert "4/4" in s.getvalue() and "frames/s" in s.getvalue()
