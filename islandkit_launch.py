"""The ``islandkit`` command's entry point: Ctrl-C, SIGTERM or SIGHUP while islandkit and numpy are
still being imported give one line and the usual exit status, not a traceback.

It lives outside the ``islandkit`` package because importing anything inside it runs the package's
``__init__`` (numpy, scipy, the registry) before a handler could be set.
"""
import signal
import sys


def _stop(signum, frame):
    raise KeyboardInterrupt(signum)


def main() -> int:
    saved = {}
    for signum in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(signum) != signal.SIG_IGN:
            saved[signum] = signal.signal(signum, _stop)
    try:
        from islandkit.cli import main as run
    except KeyboardInterrupt as exc:
        signum = exc.args[0] if exc.args and isinstance(exc.args[0], int) else signal.SIGINT
        if signum == signal.SIGINT:
            print("islandkit: interrupted", file=sys.stderr)
        else:
            print(f"islandkit: terminated by {signal.Signals(signum).name}", file=sys.stderr)
        return 128 + signum
    for signum, handler in saved.items():
        signal.signal(signum, handler)
    return run()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
