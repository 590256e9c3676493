"""``python -m ikgym`` and the ``ikgym`` command: the command line of ikgym.benchmarks.cli."""

import sys

#: exit code of a run stopped by Ctrl-C (128 + SIGINT), as shells report it
INTERRUPTED = 130


def run() -> int:
    """The command line; a Ctrl-C while its modules are still loading is one line and exit code
    130, as it is once the command runs (instead of Python's traceback of the import)."""
    try:
        from ikgym.benchmarks.cli import main
    except KeyboardInterrupt:
        print("ikgym: interrupted while starting; nothing was run", file=sys.stderr)
        return INTERRUPTED
    return main()


if __name__ == "__main__":
    sys.exit(run())
