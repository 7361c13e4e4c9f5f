"""The logged time series written to a Parquet file while the flight goes (issue 12).

A long flight's log does not fit comfortably in memory — two hours at 100 Hz are 260 MB of
float64 — so :func:`~quadmpc.simulate` can write it to a file as it goes (its
``series_file``), a row group of at least :data:`ROW_GROUP` rows at a time, and keep in
memory only every k-th logged row, at most :data:`KEPT_ROWS`, for the figures: memory then
does not grow with the flight. :func:`parquet_options` is the encoding of every table
quadmpc writes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: Most logged rows a flight writing its series to a file keeps in memory (every k-th).
KEPT_ROWS = 50_000

#: Fewest rows of a row group of the series file (the last one may be shorter).
ROW_GROUP = 50_000


def parquet_options(frame: Any) -> dict[str, Any]:
    """Parquet writing options for the :class:`pandas.DataFrame` ``frame``: zstd, floating
    columns byte-stream-split (their bytes grouped by significance, which compresses
    sampled signals about 30 % better than plain encoding) and without dictionary, the
    other columns dictionary-encoded."""
    import pandas as pd

    floats = [str(c) for c in frame.columns if pd.api.types.is_float_dtype(frame[c].dtype)]
    others = [str(c) for c in frame.columns if str(c) not in set(floats)]
    return {"compression": "zstd", "use_dictionary": others, "use_byte_stream_split": floats}


class SeriesWriter:
    """Append data frames of the same columns to a Parquet file, in row groups of at least
    :data:`ROW_GROUP` rows; :meth:`close` writes what is pending and ends the file.

    Parameters
    ----------
    path : path-like
        The file (created or replaced on the first row group).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._pending: list[Any] = []
        self._rows = 0
        self._writer: Any = None

    def write(self, frame: Any) -> None:
        """Append the rows of ``frame``."""
        self._pending.append(frame)
        self._rows += len(frame)
        if self._rows >= ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        import pandas as pd
        import pyarrow as pa
        import pyarrow.parquet as pq

        frame = pd.concat(self._pending, ignore_index=True)
        table = pa.Table.from_pandas(frame, preserve_index=False)
        if self._writer is None:
            self._writer = pq.ParquetWriter(self.path, table.schema, **parquet_options(frame))
        self._writer.write_table(table)
        self._pending, self._rows = [], 0

    def close(self) -> None:
        """Write the pending rows and close the file (a valid Parquet file from then on)."""
        try:
            self._flush()
        finally:
            if self._writer is not None:
                self._writer.close()
                self._writer = None
