"""A study's results on disk: Parquet chunks and a ``manifest.json``, written atomically.

Layout of an output directory::

    manifest.json            what the study is and which chunks are done (see below)
    chunk-000000.parquet     rows [0, chunk_size)
    chunk-000001.parquet     rows [chunk_size, 2 chunk_size)
    ...
    .lock                    held (flock) by the process writing the study

Each chunk file holds one row per sample: ``index`` (int64), one float64 column per quantity
of the specification (canonical order), ``status`` (dictionary-encoded string, the dictionary
being the study's whole status list), ``captured`` (bool), ``peak_force_n`` and
``cycle_time_s`` (float64). Its Parquet key-value metadata carries the study's configuration
hash, the chunk number and its index range.

The manifest is JSON::

    {
      "format": "peginsert.study/1",
      "package_version": "0.1.0",
      "config_hash": "<sha256 hex>",
      "seed": 0, "sampler": "sobol", "n": 100000, "chunk_size": 10000, "n_chunks": 10,
      "statuses": ["inserted", "not_captured", "over_force_limit", "diverged"],
      "quantities": ["dx", "dy", ...],
      "columns": [{"name": "index", "type": "int64"}, ...],
      "config": { ...everything hashed into config_hash... },
      "complete": false,
      "chunks": [{"chunk": 0, "file": "chunk-000000.parquet", "start": 0, "stop": 10000,
                  "rows": 10000, "sha256": "<hex of the file>"}, ...]
    }

Every file is written to a temporary name, fsynced, and moved into place with ``os.replace``
(then the directory is fsynced), the manifest last: a process killed at any instant leaves the
previous manifest and only whole chunk files behind, and a chunk written but not yet listed is
simply redone on resume.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import pyarrow as pa  # type: ignore[import-untyped, unused-ignore]
import pyarrow.parquet as pq  # type: ignore[import-untyped, unused-ignore]
from numpy.typing import NDArray

from peginsert._core import __version__
from peginsert.errors import ConfigError
from peginsert.files import TEMP_MARK, not_regular, write_bytes_atomic
from peginsert.study._hashing import sha256_hex

if sys.platform != "win32":
    import fcntl

__all__ = [
    "MANIFEST_FORMAT",
    "MANIFEST_NAME",
    "OUTPUT_COLUMNS",
    "StudyDirectoryError",
    "StudyStore",
    "StudyWarning",
    "check_study_directory",
    "chunk_filename",
    "chunk_table",
    "iter_chunks",
    "load_results",
    "read_column",
    "read_manifest",
    "result_schema",
    "status_codes",
]

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "peginsert.study/1"
#: The outcome columns, after ``index`` and the quantity columns.
OUTPUT_COLUMNS: tuple[str, ...] = ("status", "captured", "peak_force_n", "cycle_time_s")

_LOCK_NAME = ".lock"
_META_PREFIX = b"peginsert."


class StudyDirectoryError(ConfigError):
    """The output directory cannot take this study: it holds another study, this study without
    ``resume=True``, unrelated files, an unreadable manifest, or another process is writing it.
    ``value`` is the directory, ``allowed`` says what is wrong and what to do."""

    def __init__(self, directory: str | os.PathLike[str], problem: str) -> None:
        super().__init__("out_dir", str(directory), problem, None)

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.value, self.allowed))

    def _message(self) -> str:
        return f"study directory {self.value}: {self.allowed}"


class StudyWarning(UserWarning):
    """Something found in a study directory was not right and has been repaired (a chunk that
    is corrupt, foreign or missing is redone)."""


def chunk_filename(chunk: int) -> str:
    """File name of chunk number ``chunk``."""
    return f"chunk-{chunk:06d}.parquet"


def result_schema(quantities: Sequence[str]) -> pa.Schema:
    """Arrow schema of a chunk (without its key-value metadata)."""
    fields = [pa.field("index", pa.int64(), nullable=False)]
    fields += [pa.field(q, pa.float64(), nullable=False) for q in quantities]
    fields += [
        pa.field("status", pa.dictionary(pa.int8(), pa.string()), nullable=False),
        pa.field("captured", pa.bool_(), nullable=False),
        pa.field("peak_force_n", pa.float64(), nullable=False),
        pa.field("cycle_time_s", pa.float64(), nullable=False),
    ]
    return pa.schema(fields)


def _chunk_metadata(config_hash: str, chunk: int, start: int, stop: int) -> dict[bytes, bytes]:
    return {
        b"peginsert.config_hash": config_hash.encode(),
        b"peginsert.chunk": str(chunk).encode(),
        b"peginsert.start": str(start).encode(),
        b"peginsert.stop": str(stop).encode(),
    }


def chunk_table(
    start: int,
    inputs: Mapping[str, NDArray[np.float64]],
    outputs: Mapping[str, NDArray[Any]],
    *,
    quantities: Sequence[str],
    statuses: Sequence[str],
    config_hash: str,
    chunk: int,
) -> pa.Table:
    """The Arrow table of one chunk: rows ``start .. start + m - 1``.

    Parameters
    ----------
    start : int
        Index of the first row.
    inputs : mapping
        Quantity name -> float64 array, shape (m,), for every name of ``quantities``.
    outputs : mapping
        The checked evaluator outputs (see :func:`~peginsert.study.evaluator.check_outputs`).
    quantities : sequence of str
        The quantity columns, in order.
    statuses : sequence of str
        The status names (the dictionary of the ``status`` column).
    config_hash, chunk : str, int
        Written into the Parquet key-value metadata.
    """
    m = int(np.asarray(outputs["status"]).shape[0])
    columns = [pa.array(np.arange(start, start + m, dtype=np.int64))]
    columns += [pa.array(np.asarray(inputs[q], dtype=np.float64)) for q in quantities]
    columns.append(
        pa.DictionaryArray.from_arrays(
            pa.array(np.asarray(outputs["status"], dtype=np.int8)), pa.array(list(statuses), pa.string())
        )
    )
    columns.append(pa.array(np.asarray(outputs["captured"], dtype=np.bool_)))
    columns.append(pa.array(np.asarray(outputs["peak_force_n"], dtype=np.float64)))
    columns.append(pa.array(np.asarray(outputs["cycle_time_s"], dtype=np.float64)))
    schema = result_schema(quantities).with_metadata(_chunk_metadata(config_hash, chunk, start, start + m))
    return pa.Table.from_arrays(columns, schema=schema)


def _table_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    data: bytes = sink.getvalue().to_pybytes()
    return data


# -- manifest ----------------------------------------------------------------------------------


def read_manifest(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a study directory, as a dict.

    Raises :class:`StudyDirectoryError` when there is none or it is unreadable.
    """
    path = Path(out_dir) / MANIFEST_NAME
    with contextlib.suppress(OSError):
        kind = not_regular(path.stat().st_mode)
        if kind is not None and kind != "a directory":  # a FIFO would be waited on forever
            raise StudyDirectoryError(out_dir, f"{MANIFEST_NAME} is {kind}, not a manifest; delete it")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyDirectoryError(out_dir, f"no {MANIFEST_NAME}: not a peginsert study directory") from None
    except IsADirectoryError:
        raise StudyDirectoryError(
            out_dir, f"{MANIFEST_NAME} is a directory, not a manifest; delete the directory"
        ) from None
    except NotADirectoryError:
        raise StudyDirectoryError(out_dir, "not a directory: not a peginsert study directory") from None
    except UnicodeDecodeError as e:
        raise StudyDirectoryError(
            out_dir, f"{MANIFEST_NAME} is not UTF-8 text ({e.reason} at byte {e.start}); delete the directory"
        ) from None
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as e:
        raise StudyDirectoryError(out_dir, f"{MANIFEST_NAME} is not valid JSON ({e}); delete the directory") from None
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        found = manifest.get("format") if isinstance(manifest, dict) else type(manifest).__name__
        raise StudyDirectoryError(out_dir, f"{MANIFEST_NAME} has format {found!r}, expected {MANIFEST_FORMAT!r}")
    for key, ok, expected in _MANIFEST_FIELDS:
        if key not in manifest or not ok(manifest[key]):
            got = f"= {manifest[key]!r}" if key in manifest else "missing"
            raise StudyDirectoryError(
                out_dir, f"{MANIFEST_NAME}: {key} {got}, expected {expected}; delete the directory"
            )
    return manifest


def _count(v: Any, least: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= least


def _names(v: Any, least: int) -> bool:
    return isinstance(v, list) and len(v) >= least and all(isinstance(x, str) for x in v)


#: The manifest's fields a study relies on, with their checks: a damaged manifest is a named
#: error, never a KeyError or a division by zero.
_MANIFEST_FIELDS: tuple[tuple[str, Any, str], ...] = (
    ("config_hash", lambda v: isinstance(v, str), "a string"),
    ("seed", lambda v: _count(v, 0), "an integer >= 0"),
    ("sampler", lambda v: isinstance(v, str), "a string"),
    ("n", lambda v: _count(v, 0), "an integer >= 0"),
    ("chunk_size", lambda v: _count(v, 1), "an integer >= 1"),
    ("n_chunks", lambda v: _count(v, 0), "an integer >= 0"),
    ("chunks", lambda v: isinstance(v, (list, dict)), "a list of the chunks done"),
    ("quantities", lambda v: _names(v, 0), "a list of the quantity columns"),
    ("statuses", lambda v: _names(v, 1), "a list of the status names"),
)


def _describe(manifest: Mapping[str, Any]) -> str:
    return (
        f"config hash {str(manifest.get('config_hash'))[:12]}..., sampler {manifest.get('sampler')}, "
        f"seed {manifest.get('seed')}, n {manifest.get('n')}, {len(manifest.get('chunks', []))} of "
        f"{manifest.get('n_chunks')} chunks done"
    )


# -- the store ---------------------------------------------------------------------------------


class StudyStore:
    """The writer of one study directory. Open it with :meth:`open`; write chunks with
    :meth:`write_chunk`; :meth:`close` it to flush the manifest and release the directory's
    lock.

    Attributes
    ----------
    path : Path
        The directory.
    chunk_size, n_chunks : int
        Rows per chunk (the last may be shorter) and the number of chunks.
    done : set of int
        Chunks written and verified.
    redone : dict of int to str
        Chunks the manifest listed that were found corrupt, foreign or missing (chunk ->
        reason); they are to be redone.
    """

    def __init__(
        self,
        path: Path,
        manifest: dict[str, Any],
        entries: dict[int, dict[str, Any]],
        redone: dict[int, str],
        lock: IO[bytes] | None,
    ) -> None:
        self.path = path
        self._manifest = manifest
        self._entries = entries
        self.redone = redone
        self._lock = lock
        self.config_hash: str = manifest["config_hash"]
        self.n: int = manifest["n"]
        self.chunk_size: int = manifest["chunk_size"]
        self.n_chunks: int = manifest["n_chunks"]
        self.quantities: tuple[str, ...] = tuple(manifest["quantities"])
        self.statuses: tuple[str, ...] = tuple(manifest["statuses"])
        self._schema = result_schema(self.quantities)
        self._last_flush = 0.0
        self._flush_cost = 0.0
        self._dirty = False

    @property
    def done(self) -> set[int]:
        return set(self._entries)

    def chunk_range(self, chunk: int) -> tuple[int, int]:
        """``(start, stop)`` of chunk number ``chunk``."""
        start = chunk * self.chunk_size
        return start, min(start + self.chunk_size, self.n)

    def rows_done(self) -> int:
        """Rows in the chunks done."""
        return sum(int(e["rows"]) for e in self._entries.values())

    @classmethod
    def open(
        cls,
        out_dir: str | os.PathLike[str],
        *,
        config_hash: str,
        config: Mapping[str, Any],
        seed: int,
        sampler: str,
        n: int,
        chunk_size: int | None,
        quantities: Sequence[str],
        statuses: Sequence[str],
        resume: bool,
        default_chunk_size: int,
    ) -> StudyStore:
        """Open ``out_dir`` for a study, creating it if need be.

        A new or empty directory starts the study. A directory holding a manifest is refused
        unless ``resume`` is true and the manifest's config hash is ``config_hash``; then its
        chunks are verified and those corrupt, foreign or missing are dropped, to be redone.
        ``chunk_size`` None takes the manifest's on resume, else ``default_chunk_size``.

        Raises
        ------
        StudyDirectoryError
            The directory holds another study, this study without ``resume``, unrelated files,
            a study with another chunk size, or another process holds its lock.
        """
        path = Path(out_dir)
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StudyDirectoryError(path, f"cannot create it ({e.strerror})") from None
        if not path.is_dir():
            raise StudyDirectoryError(path, "not a directory")
        lock = _lock(path)
        try:
            return cls._open_locked(
                path,
                lock,
                config_hash=config_hash,
                config=config,
                seed=seed,
                sampler=sampler,
                n=n,
                chunk_size=chunk_size,
                quantities=quantities,
                statuses=statuses,
                resume=resume,
                default_chunk_size=default_chunk_size,
            )
        except BaseException:
            _unlock(lock)
            raise

    @classmethod
    def _open_locked(
        cls,
        path: Path,
        lock: IO[bytes] | None,
        *,
        config_hash: str,
        config: Mapping[str, Any],
        seed: int,
        sampler: str,
        n: int,
        chunk_size: int | None,
        quantities: Sequence[str],
        statuses: Sequence[str],
        resume: bool,
        default_chunk_size: int,
    ) -> StudyStore:
        for entry in path.iterdir():
            if entry.name.startswith(".") and TEMP_MARK in entry.name:
                entry.unlink(missing_ok=True)  # left by a killed writer
        has_manifest = (path / MANIFEST_NAME).exists()
        entries: dict[int, dict[str, Any]] = {}
        redone: dict[int, str] = {}
        listed: Any = []
        if has_manifest:
            old = read_manifest(path)
            listed = old.get("chunks", [])
            if old.get("config_hash") != config_hash:
                raise StudyDirectoryError(
                    path,
                    f"holds a different study ({_describe(old)}); this one has config hash {config_hash[:12]}... "
                    "(resuming needs the same tolerances, evaluator, sampler, seed and n): "
                    "choose another directory or delete this one",
                )
            if not resume:
                raise StudyDirectoryError(
                    path,
                    f"holds this study already ({_describe(old)}); pass resume=True to continue it, "
                    "or choose another directory",
                )
            if chunk_size is None:
                chunk_size = int(old["chunk_size"])
            elif chunk_size != old.get("chunk_size"):
                raise StudyDirectoryError(
                    path, f"the study was run with chunk_size={old.get('chunk_size')}; resume it with that chunk size"
                )
        else:
            _check_empty(path)
            if chunk_size is None:
                chunk_size = default_chunk_size
        n_chunks = -(-n // chunk_size)
        manifest: dict[str, Any] = {
            "format": MANIFEST_FORMAT,
            "package_version": __version__,
            "config_hash": config_hash,
            "seed": seed,
            "sampler": sampler,
            "n": n,
            "chunk_size": chunk_size,
            "n_chunks": n_chunks,
            "statuses": list(statuses),
            "quantities": list(quantities),
            "columns": [{"name": f.name, "type": str(f.type)} for f in result_schema(quantities)],
            "config": dict(config),
            "complete": False,
            "chunks": [],
        }
        store = cls(path, manifest, entries, redone, lock)
        if has_manifest:
            for entry in listed if isinstance(listed, list) else []:
                chunk = entry.get("chunk") if isinstance(entry, dict) else None
                if not isinstance(chunk, int) or not 0 <= chunk < n_chunks or chunk in entries:
                    continue
                problem = store._verify(chunk, entry)
                if problem is None:
                    entries[chunk] = dict(entry)
                else:
                    redone[chunk] = problem
                    (path / chunk_filename(chunk)).unlink(missing_ok=True)
            for chunk, problem in sorted(redone.items()):
                warnings.warn(f"{path}: chunk {chunk} is {problem}; redoing it", StudyWarning, stacklevel=4)
        store.flush()
        return store

    def _verify(self, chunk: int, entry: Mapping[str, Any]) -> str | None:
        """None if the listed chunk is sound, else what is wrong with it."""
        start, stop = self.chunk_range(chunk)
        name = chunk_filename(chunk)
        if entry.get("file") != name or entry.get("start") != start or entry.get("stop") != stop:
            return "listed with a wrong file name or index range"
        try:
            data = (self.path / name).read_bytes()
        except FileNotFoundError:
            return "missing"
        except OSError as e:
            return f"unreadable ({e.strerror})"
        if sha256_hex(data) != entry.get("sha256"):
            return "corrupt (its sha256 does not match the manifest)"
        try:
            table = pq.read_table(pa.BufferReader(data))
        except Exception as e:  # noqa: BLE001 - any failure to parse means a bad file
            return f"unreadable as Parquet ({type(e).__name__})"
        meta = table.schema.metadata or {}
        if meta.get(b"peginsert.config_hash") != self.config_hash.encode():
            return "foreign (written by another study)"
        if meta.get(b"peginsert.chunk") != str(chunk).encode():
            return "foreign (another chunk's file)"
        if not table.schema.remove_metadata().equals(self._schema):
            return "of the wrong schema"
        index = table.column("index").to_numpy()
        if table.num_rows != stop - start or not np.array_equal(index, np.arange(start, stop)):
            return f"of the wrong index range (expected {start}..{stop - 1})"
        return None

    def write_chunk(self, chunk: int, table: pa.Table) -> None:
        """Write chunk number ``chunk`` (atomically) and list it in the manifest."""
        start, stop = self.chunk_range(chunk)
        if table.num_rows != stop - start:
            raise ValueError(f"chunk {chunk} has {table.num_rows} rows, expected {stop - start}")
        data = _table_bytes(table)
        name = chunk_filename(chunk)
        write_bytes_atomic(self.path / name, data)
        self._entries[chunk] = {
            "chunk": chunk,
            "file": name,
            "start": start,
            "stop": stop,
            "rows": stop - start,
            "sha256": sha256_hex(data),
        }
        self._dirty = True
        # Rewrite the manifest after every chunk, unless that would cost more than about 5 %
        # of the run (a manifest of very many chunks): a chunk written but not yet listed is
        # only redone on resume.
        if time.monotonic() - self._last_flush >= 20.0 * self._flush_cost:
            self.flush()

    def flush(self, *, complete: bool | None = None) -> None:
        """Write the manifest (atomically) with the chunks done."""
        t0 = time.monotonic()
        if complete is not None:
            self._manifest["complete"] = complete
        self._manifest["chunks"] = [self._entries[c] for c in sorted(self._entries)]
        text = json.dumps(self._manifest, indent=1, sort_keys=False, allow_nan=False) + "\n"
        write_bytes_atomic(self.path / MANIFEST_NAME, text.encode("utf-8"))
        self._dirty = False
        self._last_flush = time.monotonic()
        self._flush_cost = self._last_flush - t0

    def close(self) -> None:
        """Flush the manifest if need be (marking it complete when every chunk is done) and
        release the lock."""
        try:
            complete = len(self._entries) == self.n_chunks
            if self._dirty or complete != self._manifest["complete"]:
                self.flush(complete=complete)
        finally:
            _unlock(self._lock)
            self._lock = None


def _check_empty(path: Path) -> None:
    """Refuse a directory holding files but no study (the lock and a killed writer's temporary
    files aside)."""
    others = sorted(
        e.name for e in path.iterdir() if e.name != _LOCK_NAME and not (e.name.startswith(".") and TEMP_MARK in e.name)
    )
    if others:
        raise StudyDirectoryError(
            path,
            f"is not empty ({', '.join(others[:3])}{', ...' if len(others) > 3 else ''}) and holds no "
            f"study {MANIFEST_NAME}: choose a new or empty directory",
        )


def check_study_directory(out_dir: str | os.PathLike[str], *, resume: bool) -> None:
    """Refuse, before any work, a directory that :meth:`StudyStore.open` would refuse whatever the
    study: a path that is not a directory, a directory holding files but no study, or, to
    resume, one without a sound manifest (:func:`read_manifest`). Raises
    :class:`StudyDirectoryError`."""
    path = Path(out_dir)
    if path.exists() and not path.is_dir():
        raise StudyDirectoryError(path, "not a directory (a file of that name exists): choose a new or empty directory")
    if resume:
        read_manifest(path)
    elif path.is_dir() and not (path / MANIFEST_NAME).exists():
        _check_empty(path)


def _lock(path: Path) -> IO[bytes] | None:
    if sys.platform == "win32":  # pragma: no cover
        return None
    f = open(path / _LOCK_NAME, "ab")  # noqa: SIM115 - held open for the lock's lifetime
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise StudyDirectoryError(path, "another process is writing a study in it (its lock is held)") from None
    return f


def _unlock(lock: IO[bytes] | None) -> None:
    if lock is not None and sys.platform != "win32":
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_UN)
        finally:
            lock.close()


# -- reading -----------------------------------------------------------------------------------


#: What to do about a damaged chunk (the command line's option and the API's argument).
_REDO = "resume the study (--resume, or resume=True) to redo it"


def _chunk_files(out_dir: Path, manifest: Mapping[str, Any]) -> Iterable[tuple[dict[str, Any], bytes]]:
    chunks = manifest.get("chunks", [])
    listed: list[Any] = chunks if isinstance(chunks, list) else []
    for entry in listed:
        if not (
            isinstance(entry, dict)
            and _count(entry.get("chunk"), 0)
            and isinstance(entry.get("file"), str)
            and isinstance(entry.get("sha256"), str)
        ):
            raise StudyDirectoryError(
                out_dir,
                f"{MANIFEST_NAME}: the chunk entry {entry!r} lacks chunk, file or sha256; {_REDO}",
            )
    for entry in sorted(listed, key=lambda e: int(e["chunk"])):
        try:
            data = (out_dir / entry["file"]).read_bytes()
        except FileNotFoundError:
            raise StudyDirectoryError(
                out_dir, f"chunk {entry['chunk']} ({entry['file']}) is missing; {_REDO}"
            ) from None
        if sha256_hex(data) != entry["sha256"]:
            raise StudyDirectoryError(out_dir, f"chunk {entry['chunk']} is corrupt (sha256 mismatch); {_REDO}")
        yield entry, data


def load_results(out_dir: str | os.PathLike[str], columns: Sequence[str] | None = None) -> pa.Table:
    """The rows of a study directory as one Arrow table, sorted by ``index``.

    Parameters
    ----------
    out_dir : path
        The study directory.
    columns : sequence of str, optional
        Columns to read (default all; ``index`` is always included).

    Returns
    -------
    pyarrow.Table
        The rows of the chunks the manifest lists (all of them once the study is complete),
        with the chunk schema of the module docstring (without the per-chunk metadata).
        Every chunk's sha256 is checked against the manifest.
    """
    path = Path(out_dir)
    manifest = read_manifest(path)
    quantities = list(manifest["quantities"])
    schema = result_schema(quantities)
    cols = None if columns is None else ["index"] + [c for c in columns if c != "index"]
    if cols is not None:
        unknown = [c for c in cols if c not in schema.names]
        if unknown:
            raise ConfigError("columns", unknown[0], f"one of {', '.join(schema.names)}")
        schema = pa.schema([schema.field(c) for c in cols])
    tables = [
        pq.read_table(pa.BufferReader(data), columns=cols).replace_schema_metadata(None)
        for _, data in _chunk_files(path, manifest)
    ]
    if not tables:
        return schema.empty_table()
    table = pa.concat_tables(tables)
    index = table.column("index").to_numpy()
    if index.size > 1 and not bool(np.all(index[1:] > index[:-1])):
        table = table.sort_by("index")
    return table


def iter_chunks(out_dir: str | os.PathLike[str], columns: Sequence[str] | None = None) -> Iterator[pa.Table]:
    """The chunks a study directory's manifest lists, in index order, one Arrow table each
    (only ``columns`` if given), every file's sha256 checked: for a pass over a study too large
    to load at once."""
    path = Path(out_dir)
    manifest = read_manifest(path)
    for _, data in _chunk_files(path, manifest):
        yield pq.read_table(pa.BufferReader(data), columns=None if columns is None else list(columns))


def status_codes(column: pa.ChunkedArray | pa.Array, statuses: Sequence[str]) -> NDArray[np.int8]:
    """The ``status`` column as int8 codes, positions in ``statuses``."""
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    parts = []
    for arr in chunks:
        lookup = np.array([list(statuses).index(s) for s in arr.dictionary.to_pylist()], dtype=np.int8)
        parts.append(lookup[arr.indices.to_numpy(zero_copy_only=False)])
    return np.concatenate(parts) if parts else np.empty(0, dtype=np.int8)


def read_column(out_dir: str | os.PathLike[str], name: str) -> NDArray[Any]:
    """One column of a study directory as a numpy array in index order; ``status`` as its int8
    codes (positions in the manifest's ``statuses``)."""
    statuses = list(read_manifest(out_dir)["statuses"])
    parts: list[NDArray[Any]] = []
    for table in iter_chunks(out_dir, [name]):
        col = table.column(name)
        parts.append(status_codes(col, statuses) if name == "status" else col.to_numpy())
    if not parts:
        return np.empty(0, dtype=np.int8 if name == "status" else np.float64)
    return np.concatenate(parts)
