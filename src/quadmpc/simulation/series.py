"""The logged time series written to a Parquet file while the flight goes (issue 12).

A long flight's log does not fit comfortably in memory — two hours at 100 Hz are 260 MB of
float64 — so :func:`~quadmpc.simulate` can write it to a file as it goes (its
``series_file``), a row group of at least :data:`ROW_GROUP` rows at a time, and keep in
memory only every k-th logged row, at most :data:`KEPT_ROWS`, for the figures: memory then
does not grow with the flight. :func:`parquet_options` is the encoding of every table
quadmpc writes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadmpc.errors import ShapeError

if TYPE_CHECKING:
    import pyarrow as pa

#: Most logged rows a flight writing its series to a file keeps in memory (every k-th).
KEPT_ROWS = 50_000

#: Fewest rows of a row group of the series file (the last one may be shorter).
ROW_GROUP = 50_000


def parquet_options(schema: pa.Schema) -> dict[str, Any]:
    """Parquet writing options for a table of :class:`pyarrow.Schema` ``schema``: zstd,
    floating columns byte-stream-split (their bytes grouped by significance, which
    compresses sampled signals about 30 % better than plain encoding) and without
    dictionary, the other columns dictionary-encoded."""
    import pyarrow as pa

    floats = [f.name for f in schema if pa.types.is_floating(f.type)]
    others = [f.name for f in schema if f.name not in set(floats)]
    return {"compression": "zstd", "use_dictionary": others, "use_byte_stream_split": floats}


def arrow_array(values: Any) -> pa.Array:
    """A numpy column (shape (n,)) as a :class:`pyarrow.Array`, NaN as null: the array
    pandas would give pyarrow (:meth:`pyarrow.Table.from_pandas`).

    A boolean, integer or floating column (in the machine's byte order) is built from its
    buffers, not by :func:`pyarrow.array`, whose first call imports pandas (half a second)
    to check whether ``values`` is a pandas object: a flight then writes its files without
    pandas. A contiguous column's memory is shared, not copied: it must not change before
    the array is written. Any other column goes to :func:`pyarrow.array`.
    """
    import pyarrow as pa

    a = np.ascontiguousarray(values)
    if a.ndim != 1:
        raise ShapeError(f"a column must be one-dimensional, got shape {a.shape}")
    if a.dtype.kind not in "biuf":
        return pa.array(a, from_pandas=True)
    if not a.dtype.isnative:
        a = a.astype(a.dtype.newbyteorder("="))
    if a.dtype.kind == "b":
        bits = np.packbits(a, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), a.size, [None, pa.py_buffer(bits)])
    valid, nulls = None, 0
    if a.dtype.kind == "f":
        missing = np.isnan(a)
        nulls = int(np.count_nonzero(missing))
        if nulls:
            valid = pa.py_buffer(np.packbits(~missing, bitorder="little"))
    kind = pa.from_numpy_dtype(a.dtype)
    return pa.Array.from_buffers(kind, a.size, [valid, pa.py_buffer(a)], null_count=nulls)


def arrow_categories(codes: np.ndarray, categories: Sequence[str]) -> pa.DictionaryArray:
    """The text column ``categories[codes]``, dictionary-encoded (:func:`arrow_array`'s
    way: without pandas) with the smallest codes that hold them, as a
    :class:`pandas.Categorical` is written; it reads back as one."""
    import pyarrow as pa

    data = [str(c).encode() for c in categories]
    offsets = np.cumsum([0, *map(len, data)], dtype=np.int32)
    buffers = [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))]
    words = pa.Array.from_buffers(pa.string(), len(data), buffers)
    width = next(t for t in (np.int8, np.int16, np.int32) if len(data) <= np.iinfo(t).max)
    return pa.DictionaryArray.from_arrays(arrow_array(codes.astype(width)), words)


def as_table(part: Any) -> pa.Table:
    """``part`` as a :class:`pyarrow.Table`: a table as it is; named columns (pyarrow
    arrays, or numpy columns turned by :func:`arrow_array`) in their order; a
    :class:`pandas.DataFrame` by :meth:`pyarrow.Table.from_pandas` (without its index)."""
    import pyarrow as pa

    if isinstance(part, pa.Table):
        return part
    if not isinstance(part, Mapping):  # a data frame
        return pa.Table.from_pandas(part, preserve_index=False)
    columns = [c if isinstance(c, pa.Array) else arrow_array(c) for c in part.values()]
    return pa.Table.from_arrays(columns, names=list(part))


class SeriesWriter:
    """Append parts of the same columns (:func:`as_table`: tables, named columns or data
    frames) to a Parquet file, in row groups of at least :data:`ROW_GROUP` rows;
    :meth:`close` writes what is pending and ends the file.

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

    def write(self, part: Any) -> None:
        """Append the rows of ``part``."""
        table = as_table(part)
        self._pending.append(table)
        self._rows += table.num_rows
        if self._rows >= ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.concat_tables(self._pending)
        if self._writer is None:
            options = parquet_options(table.schema)
            self._writer = pq.ParquetWriter(self.path, table.schema, **options)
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
