"""lenssim.frame.writer.FrameWriter: order, bounded depth, errors at the caller, interrupts."""

import threading
import time

import pytest

from lenssim.frame.writer import FrameWriter


def test_jobs_run_in_order_and_done_runs_on_the_callers_thread():
    seen, threads = [], []
    main = threading.get_ident()
    with FrameWriter() as w:
        for i in range(6):
            w.submit(
                lambda i=i: (threads.append(threading.get_ident()), i)[1],
                lambda v: seen.append((v, threading.get_ident())),
            )
    assert [v for v, _ in seen] == list(range(6))
    assert {t for _, t in seen} == {main}
    assert main not in threads  # the jobs ran on the writer's thread


def test_unthreaded_writer_gives_the_same_results():
    out = {}
    for threaded in (True, False):
        got = []
        with FrameWriter(threaded=threaded) as w:
            for i in range(5):
                w.submit(lambda i=i: i * i, got.append)
        out[threaded] = got
    assert out[True] == out[False] == [0, 1, 4, 9, 16]


def test_submit_blocks_while_depth_jobs_wait():
    """Depth 1: the second submit returns only once the first job has finished."""
    gate = threading.Event()
    finished = []
    w = FrameWriter(depth=1)
    w.submit(lambda: (gate.wait(5), finished.append(1)))
    t = threading.Thread(target=lambda: w.submit(lambda: finished.append(2)))
    t.start()
    time.sleep(0.2)
    assert t.is_alive() and finished == []  # still waiting for room
    gate.set()
    t.join(5)
    w.close()
    assert finished == [1, 2]


def test_a_job_error_surfaces_at_the_next_submit_after_the_finished_jobs_done():
    done = []

    def bad():
        raise OSError(28, "No space left on device")

    w = FrameWriter(depth=2)
    w.submit(lambda: "a", done.append)
    w.submit(bad, done.append)
    time.sleep(0.2)
    with pytest.raises(OSError, match="No space"):
        w.submit(lambda: "never", done.append)
    w.close()
    assert done == ["a"]


def test_a_job_error_surfaces_at_close():
    w = FrameWriter()
    w.submit(lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        w.close()


def test_an_exception_in_the_caller_waits_for_the_job_in_flight_and_drops_its_done():
    started, gate, done, finished = threading.Event(), threading.Event(), [], []

    def slow():
        started.set()
        gate.wait(5)
        finished.append("whole")
        return "x"

    with pytest.raises(KeyboardInterrupt):
        with FrameWriter(depth=2) as w:
            w.submit(slow, done.append)
            w.submit(lambda: finished.append("not started"), done.append)
            started.wait(5)
            threading.Timer(0.2, gate.set).start()
            raise KeyboardInterrupt
    assert finished == ["whole"]  # the job in flight completed; the queued one was dropped
    assert done == []  # no manifest line for it: resume renders it again


def test_depth_must_be_positive():
    with pytest.raises(ValueError):
        FrameWriter(depth=0)


def test_an_interrupt_before_the_thread_starts_leaves_cleanly(monkeypatch):
    """Ctrl-C between creating the writer's thread and starting it: leaving the ``with`` block
    re-raises the KeyboardInterrupt, not "cannot join thread before it is started"."""

    def interrupted_start(self):
        raise KeyboardInterrupt

    ran = []
    monkeypatch.setattr(threading.Thread, "start", interrupted_start)
    with pytest.raises(KeyboardInterrupt):
        with FrameWriter() as w:
            w.submit(lambda: ran.append(1))
    assert ran == []  # the queued job was dropped, not run
