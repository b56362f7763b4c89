"""Run the lenssim command in this process and SIGKILL it just before its N-th file step in OUT.

    python kill_at.py OUT N TRACE -- render scene.toml -o OUT ...

A *step* is a call of ``os.open``, ``os.fsync``, ``os.replace``, ``os.rename`` or ``os.unlink``
on a path in the folder OUT (``os.fsync`` by the path of its descriptor): creating a temporary
file, making it durable, renaming it into place, removing one. With N = 0 nothing is killed
and the steps are written to the JSON file TRACE ([[function, file name], ...]), so a test can
pick kill points from what the command really does. Used by test_kill.py.
"""

import json
import os
import signal
import sys


def main() -> int:
    out, n, trace_path = os.path.abspath(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    assert sys.argv[4] == "--"
    args = sys.argv[5:]
    steps = []

    def in_out(path) -> str | None:
        try:
            p = os.path.abspath(os.fspath(path))
        except TypeError:
            return None
        return p if p == out or os.path.dirname(p) == out else None

    def step(name, path):
        where = in_out(path)
        if where is None:
            return
        steps.append([name, os.path.basename(where) if where != out else "."])
        if len(steps) == n:
            os.kill(os.getpid(), signal.SIGKILL)

    def wrap(name, real, fd_arg=False):
        def wrapped(*a, **k):
            if fd_arg:
                try:
                    step(name, os.readlink(f"/proc/self/fd/{a[0]}"))
                except OSError:
                    pass
            elif a:
                step(name, a[1] if name in ("replace", "rename") else a[0])
            return real(*a, **k)

        return wrapped

    for name in ("open", "replace", "rename", "unlink"):
        setattr(os, name, wrap(name, getattr(os, name)))
    os.fsync = wrap("fsync", os.fsync, fd_arg=True)

    from lenssim.cli import main as lenssim_main

    try:
        rc = lenssim_main(args)
    finally:
        if n == 0:
            with open(trace_path, "w") as fh:
                json.dump(steps, fh)
    return rc


if __name__ == "__main__":
    sys.exit(main())
