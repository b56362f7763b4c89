"""How the ``lenssim`` process ends around interrupts (lenssim.cli.entry, lenssim.rendering.engine.import_native):
each case runs in a fresh interpreter, because the behaviour is the interpreter's exit."""

import signal
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def run(code: str, tmp_path, extra_path=None) -> subprocess.CompletedProcess:
    script = tmp_path / "case.py"
    script.write_text(textwrap.dedent(code))
    env = None
    if extra_path is not None:
        import os

        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(extra_path), *sys.path]))
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, env=env)


def test_an_interrupted_command_ends_with_130_without_the_teardown(tmp_path):
    """An interrupted command (130) leaves without the interpreter's teardown, where Dr.Jit and
    Mitsuba, interrupted mid-call, crashed (here an atexit handler that aborts stands in for
    that teardown); its output is flushed first."""
    res = run(
        """
        import atexit, os
        from lenssim import cli

        atexit.register(os.abort)

        def interrupted(argv=None):
            print("partial output")
            return 130

        cli.main = interrupted
        cli.entry()
    """,
        tmp_path,
    )
    assert res.returncode == 130 and res.stdout == "partial output\n", (res.returncode, res.stdout, res.stderr)


def test_a_signal_during_the_exit_of_a_finished_command_keeps_its_status(tmp_path):
    """SIGINT and SIGTERM that arrive while the interpreter exits (here from an atexit handler)
    after the command returned 0 are ignored: the status stays 0."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        res = run(
            f"""
            import atexit, os, signal, time
            from lenssim import cli

            def late():
                os.kill(os.getpid(), {int(sig)})
                time.sleep(0.2)

            atexit.register(late)
            cli.main = lambda argv=None: 0
            cli.entry()
        """,
            tmp_path,
        )
        assert res.returncode == 0, (sig, res.returncode, res.stderr)


def test_native_imports_hold_signals_until_they_are_done(tmp_path):
    """A SIGINT during the import of Dr.Jit (here a stand-in package that signals itself from
    inside its initialisation) does not interrupt it: the import completes, then the
    KeyboardInterrupt is raised."""
    fake = tmp_path / "fake"
    (fake / "drjit").mkdir(parents=True)
    (fake / "mitsuba").mkdir()
    (fake / "drjit" / "__init__.py").write_text(
        textwrap.dedent("""
        import os, signal, time
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # the handler would run here, in the middle of the initialisation
        INITIALISED = True
    """)
    )
    (fake / "mitsuba" / "__init__.py").write_text("INITIALISED = True\n")
    res = run(
        """
        import sys
        from lenssim.rendering import engine
        try:
            engine.import_native()
        except KeyboardInterrupt:
            import drjit, mitsuba
            print("held", drjit.INITIALISED, mitsuba.INITIALISED)
            sys.exit(0)
        print("not raised")
        sys.exit(1)
    """,
        tmp_path,
        extra_path=fake,
    )
    assert res.returncode == 0 and res.stdout.strip() == "held True True", (res.stdout, res.stderr)
