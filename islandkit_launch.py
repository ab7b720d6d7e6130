"""The ``islandkit`` command's entry point: Ctrl-C, SIGTERM or SIGHUP while islandkit and numpy are
still being imported (the package, then what the command's flags need) give one line and the usual
exit status, not a traceback.

It lives outside the ``islandkit`` package because importing anything inside it runs the package's
``__init__`` (the format registry) before a handler could be set.
"""
import signal
import sys


#: The signal that arrived during the imports, if one did.
_received: list[int] = []


def _stop(signum, frame):
    _received.append(signum)
    raise KeyboardInterrupt(signum)


def main() -> int:
    saved = {}
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(signum) != signal.SIG_IGN:
            saved[signum] = signal.signal(signum, _stop)
    try:
        from islandkit.cli import command_parser, main as run

        # The command's own imports (numpy, scipy, the stages, the formats) happen here, while
        # building its flags: still under these handlers. --version and --help import none of them.
        parser = command_parser(sys.argv[1:])
    except (KeyboardInterrupt, ImportError):
        # An interrupt inside a C extension's import can come out as that module's ImportError
        # (numpy: "PyCapsule_Import could not import module 'datetime'"): what counts is that a
        # signal arrived. An ImportError with no signal is a broken install and keeps its traceback.
        if not _received:
            raise
        signum = _received[0]
        if signum == signal.SIGINT:
            print("islandkit: interrupted", file=sys.stderr)
        else:
            print(f"islandkit: terminated by {signal.Signals(signum).name}", file=sys.stderr)
        return 128 + signum
    for signum, handler in saved.items():
        signal.signal(signum, handler)
    return run(parser=parser)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
