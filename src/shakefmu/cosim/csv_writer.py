"""The process that formats and writes a :class:`~shakefmu.cosim.observers.CSVRecorder`'s rows.

Formatting 17-digit floats is most of what recording a wide run costs (about 0.5 us a value: 70 us
a tick for the 6-DOF system's 144 columns, a third of its stepping), and it needs nothing of the
run. The recorder therefore sends its buffered rows, pickled, to this script's standard input, and
the script appends them to the file with the same ``%.17g`` format the recorder uses itself, on
another core. It is run by path (``python -I -S csv_writer.py FILE NCOLS``), so it starts without
importing shakefmu or numpy, in a session of its own, and it ignores SIGINT and SIGTERM: the
recorder ends it by closing its input once every row of the run has been sent, so an interrupted
run keeps what it computed.
"""
import pickle
import signal
import sys


def row_format(ncols):
    """The %-format of one CSV row of ``ncols`` values, the recorder's and this script's alike.

    Parameters
    ----------
    ncols : int

    Returns
    -------
    str
    """
    return ",".join(["%.17g"] * ncols)


def main(argv):
    """Append the rows pickled on standard input to a file until the input ends.

    Parameters
    ----------
    argv : list of str
        The file and the number of columns of a row.

    Returns
    -------
    int
        The exit status.
    """
    path, ncols = argv[0], int(argv[1])
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    fmt = row_format(ncols)
    inp = sys.stdin.buffer
    with open(path, "a") as f:
        while True:
            try:
                rows = pickle.load(inp)
            except EOFError:
                break
            f.write("\n".join([fmt % r for r in rows]) + "\n")
            f.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
