"""``.npz`` archives written entry by entry, large entries frame by frame.

:class:`NpzStreamWriter` writes what ``numpy.savez`` (``compress=False``) or
``numpy.savez_compressed`` (``compress=True``) writes for the same arrays in the same
order — the same zip entries (``<key>.npy``, zip64 forced), the same ``.npy`` headers,
the same data bytes and, compressed, the same deflate stream — but an entry need not
exist in memory as one array:

- :meth:`~NpzStreamWriter.add` writes a whole (small) array;
- :meth:`~NpzStreamWriter.rows` opens an entry of known shape and dtype and takes its
  rows block by block (``field.npz``'s ``vectors`` ``(n+1, |F|, 3)``, frame by frame);
- :class:`RowSpool` collects the rows of a second entry while the first is being
  written (a zip archive is written one entry after another) in a raw scratch file next
  to the archive, and :meth:`~NpzStreamWriter.add_spool` copies it in afterwards in
  chunks (``magnitudes`` ``(n+1, |F|)``).

Only the entries' timestamps (the wall clock at writing, as for ``numpy.savez``) differ
from ``numpy``'s file. Nothing here is atomic: write into a temporary path
(:mod:`polarinterp.io.atomic`).

:func:`read_rows` reads rows ``k0..k1−1`` of one entry without reading the others: a
stored (uncompressed) entry is memory-mapped, a deflated one decompressed up to ``k1``.
"""

from __future__ import annotations

import contextlib
import os
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = ["NpzStreamWriter", "RowSpool", "RowWriter", "read_rows"]

#: Bytes copied per chunk from a spool into the archive (and skipped per read in a
#: deflated entry): a constant, so that copying never holds a whole entry.
COPY_CHUNK = 1 << 20


def _header(
    fh: IO[bytes], shape: tuple[int, ...], dtype: np.dtype, fortran: bool = False
) -> None:
    """The ``.npy`` header ``numpy.lib.format.write_array`` writes for such an array."""
    d = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": fortran, "shape": shape}
    np.lib.format.write_array_header_1_0(fh, d)


class RowWriter:
    """The open entry of :meth:`NpzStreamWriter.rows`: takes its rows in order."""

    def __init__(self, fh: IO[bytes], name: str, shape: tuple[int, ...], dtype: np.dtype):
        self._fh, self.name, self.shape, self.dtype = fh, name, shape, dtype
        self.written = 0

    def write(self, rows: np.ndarray) -> None:
        """Append ``rows`` ``(b, *shape[1:])`` (cast to the entry's dtype)."""
        a = np.ascontiguousarray(rows, dtype=self.dtype)
        if a.shape[1:] != self.shape[1:] or self.written + a.shape[0] > self.shape[0]:
            raise ValueError(
                f"{self.name}: rows of shape {a.shape} do not fit an entry of shape "
                f"{self.shape} with {self.written} rows written"
            )
        self._fh.write(memoryview(a.reshape(-1)).cast("B"))
        self.written += a.shape[0]


class RowSpool:
    """Rows of a future entry, kept in a raw scratch file (not in memory) until copied.

    Parameters
    ----------
    path : path
        The scratch file (created, and removed by :meth:`NpzStreamWriter.add_spool` or
        :meth:`discard`).
    shape : tuple of int
    dtype : numpy dtype
    """

    def __init__(self, path: str | os.PathLike[str], shape: tuple[int, ...], dtype: Any):
        self.path = Path(path)
        self.shape, self.dtype = tuple(int(s) for s in shape), np.dtype(dtype)
        self._fh: IO[bytes] | None = open(self.path, "wb")
        self.written = 0

    def write(self, rows: np.ndarray) -> None:
        """Append ``rows`` (cast to the spool's dtype)."""
        a = np.ascontiguousarray(rows, dtype=self.dtype)
        if self._fh is None:
            raise ValueError(f"{self.path}: spool already closed")
        if a.shape[1:] != self.shape[1:] or self.written + a.shape[0] > self.shape[0]:
            raise ValueError(
                f"{self.path}: rows of shape {a.shape} do not fit {self.shape} "
                f"with {self.written} rows written"
            )
        self._fh.write(memoryview(a.reshape(-1)).cast("B"))
        self.written += a.shape[0]

    def close(self) -> None:
        """Flush and close the scratch file (it stays until copied or discarded)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def discard(self) -> None:
        """Close and remove the scratch file."""
        self.close()
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()


class NpzStreamWriter:
    """Write an ``.npz`` archive entry by entry (see the module notes).

    Parameters
    ----------
    path : path
        The archive (created or truncated).
    compress : bool
        Deflate every entry (``numpy.savez_compressed``), else store (``numpy.savez``).
    """

    def __init__(self, path: str | os.PathLike[str], *, compress: bool) -> None:
        self.path = Path(path)
        self.compress = compress
        self._zf = zipfile.ZipFile(
            self.path,
            mode="w",
            compression=zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED,
            allowZip64=True,
        )

    def __enter__(self) -> NpzStreamWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add(self, name: str, array: Any) -> None:
        """Write the whole entry ``name`` (the bytes ``numpy.savez`` writes).

        A numeric array (``numpy.lib.format.write_array`` would also take a 16 MiB
        iteration buffer for a zip entry).
        """
        a = np.asanyarray(array)
        if a.dtype.hasobject:
            raise ValueError(f"{name}: object arrays are not written")
        fortran = bool(a.flags.f_contiguous and not a.flags.c_contiguous)  # as savez does
        data = np.ascontiguousarray(a.T if fortran else a)
        with self._zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
            _header(fh, a.shape, a.dtype, fortran)
            fh.write(memoryview(data.reshape(-1)).cast("B"))

    @contextlib.contextmanager
    def rows(self, name: str, shape: tuple[int, ...], dtype: Any) -> Iterator[RowWriter]:
        """Open entry ``name`` of ``shape`` and ``dtype``; write its rows in the block.

        Raises
        ------
        ValueError
            Fewer rows than ``shape[0]`` were written (the archive is then unusable:
            write it to a temporary path).
        """
        shape = tuple(int(s) for s in shape)
        dt = np.dtype(dtype)
        with self._zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
            _header(fh, shape, dt)
            w = RowWriter(fh, name, shape, dt)
            yield w
            if w.written != shape[0]:
                raise ValueError(f"{name}: {w.written} of {shape[0]} rows written")

    def add_spool(self, name: str, spool: RowSpool) -> None:
        """Copy a complete :class:`RowSpool` in as entry ``name`` and remove its file."""
        spool.close()
        if spool.written != spool.shape[0]:
            raise ValueError(f"{name}: {spool.written} of {spool.shape[0]} rows spooled")
        with self._zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
            _header(fh, spool.shape, spool.dtype)
            buf = bytearray(COPY_CHUNK)
            view = memoryview(buf)
            with open(spool.path, "rb") as src:
                while got := src.readinto(buf):
                    fh.write(view[:got])
        spool.discard()

    def close(self) -> None:
        """Write the central directory and close the file."""
        self._zf.close()


def read_rows(path: str | os.PathLike[str], name: str, k0: int, k1: int) -> np.ndarray:
    """Rows ``k0..k1−1`` of entry ``name`` of an ``.npz`` archive (a copy).

    Parameters
    ----------
    path : path
    name : str
        Entry key (without ``.npy``).
    k0, k1 : int
        ``0 <= k0 <= k1 <= shape[0]``.

    Returns
    -------
    ndarray
        ``(k1 − k0, *shape[1:])``.

    Raises
    ------
    KeyError
        No such entry.
    ValueError
        A Fortran-ordered or object entry, or rows out of range.
    """
    import struct

    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(f"{name}.npy")
        with zf.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
            else:
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
            start = fh.tell() if hasattr(fh, "tell") else None
            if fortran or dtype.hasobject:
                raise ValueError(f"{path}: entry {name!r} is not a C-ordered numeric array")
            if not 0 <= k0 <= k1 <= shape[0]:
                raise ValueError(f"{path}: rows {k0}:{k1} of {name!r} out of range {shape[0]}")
            row = int(np.prod(shape[1:], dtype=np.int64)) * dtype.itemsize
            if k1 == k0 or row == 0:
                return np.empty((k1 - k0, *shape[1:]), dtype=dtype)
            if info.compress_type != zipfile.ZIP_STORED:
                remaining = k0 * row
                while remaining:
                    remaining -= len(fh.read(min(remaining, COPY_CHUNK)))
                data = fh.read((k1 - k0) * row)
                return np.frombuffer(data, dtype=dtype).reshape(k1 - k0, *shape[1:]).copy()
        # stored: the data are contiguous in the file after the local header and .npy header
        with open(path, "rb") as raw:
            raw.seek(info.header_offset)
            local = raw.read(30)
            n_name, n_extra = struct.unpack("<HH", local[26:30])
            base = info.header_offset + 30 + n_name + n_extra + int(start or 0)
        mm = np.memmap(path, dtype=dtype, mode="r", offset=base + k0 * row,
                       shape=(k1 - k0, *shape[1:]))  # fmt: skip
        out = np.array(mm)
        del mm
        return out
