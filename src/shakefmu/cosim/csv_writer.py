"""The CSV text of recorded rows, and the process that formats and writes a
:class:`~shakefmu.cosim.observers.CSVRecorder`'s rows on another core.

Every value is written in the shortest form that reads back as the same double (``0.00025``,
``-1.2345678901234566e-7``; ``nan``, ``inf``, ``-inf`` for non-finite values), formatted by orjson
(Ryu; how an exponent is written, ``1e+22`` or ``1e22``, is its version's): about 55 ns a value,
where Python's ``%.17g`` and ``repr`` cost 240 and 330. Formatting is most of what recording the
6-DOF system's 144 columns at every tick costs.

The recorder sends its buffered rows as float64 blocks (a 16-byte header of rows and columns,
then the values) to this script's standard input, and the script appends them to the file with
:func:`format_rows`, the recorder's own formatter. It is run by path (``python csv_writer.py FILE``),
so it imports numpy and orjson but not shakefmu; it runs in a session of its own and ignores
SIGINT and SIGTERM: the recorder ends it by closing its input once every row of the run has been
sent, so an interrupted run keeps what it computed.
"""
import math
import signal
import sys

#: the text of the non-finite values (orjson writes them as JSON's null)
_NON_FINITE = {math.inf: b"inf", -math.inf: b"-inf"}


def format_rows(block):
    """The CSV lines of the rows of ``block``, each value in the shortest form that reads back as
    the same double.

    Parameters
    ----------
    block : numpy.ndarray
        float64, (rows, values).

    Returns
    -------
    bytes
        A line per row, each ended by a newline.
    """
    import numpy as np
    import orjson
    opt = orjson.OPT_SERIALIZE_NUMPY
    block = np.ascontiguousarray(block, dtype=np.float64)
    if block.shape[0] == 0:
        return b""
    fine = np.isfinite(block).all(axis=1)
    if fine.all():
        return orjson.dumps(block, option=opt)[2:-2].replace(b"],[", b"\n") + b"\n"
    lines = []
    for row, ok in zip(block, fine):
        if ok:
            lines.append(orjson.dumps(row, option=opt)[1:-1])
        else:
            lines.append(b",".join(orjson.dumps(x) if math.isfinite(x) else _NON_FINITE.get(x, b"nan")
                                   for x in row.tolist()))
    return b"\n".join(lines) + b"\n"


def main(argv):
    """Append the blocks sent on standard input to a file until the input ends.

    Parameters
    ----------
    argv : list of str
        The file.

    Returns
    -------
    int
        The exit status.
    """
    import numpy as np
    path = argv[0]
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    inp = sys.stdin.buffer
    with open(path, "ab") as f:
        while True:
            head = inp.read(16)
            if len(head) < 16:
                break
            rows, cols = np.frombuffer(head, np.int64)
            data = inp.read(8 * int(rows) * int(cols))
            if len(data) < 8 * int(rows) * int(cols):  # the recorder was killed while sending
                break
            f.write(format_rows(np.frombuffer(data, np.float64).reshape(int(rows), int(cols))))
            f.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
