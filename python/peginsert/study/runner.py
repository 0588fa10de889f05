"""Running a Monte Carlo study: sample, evaluate and store chunk by chunk, then summarise.

:func:`run_study` splits ``[0, n)`` into chunks of ``chunk_size`` rows. Each chunk's inputs are
derived from the root seed and the row indices alone (see :mod:`peginsert.study.sampling`), so
the serial, threaded and Dask executors, any worker count and any resumption give the same rows
bit for bit. Only the calling process writes files; at most a few chunks per worker are in
flight, so memory stays bounded whatever ``n``.
"""

from __future__ import annotations

import importlib
import json
import os
import pickle
import sys
import tempfile
import time
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from concurrent.futures import TimeoutError as FuturesTimeout
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy  # type: ignore[import-untyped, unused-ignore]
from numpy.typing import NDArray

from peginsert._core import __version__
from peginsert.errors import ParameterError
from peginsert.progress import ticking
from peginsert.study._hashing import canonical_json
from peginsert.study.evaluator import (
    STUDY_STATUSES,
    Evaluator,
    check_outputs,
    evaluator_config,
)
from peginsert.study.sampling import Sampler, case_keys, check_sampler, check_seed, sample_inputs
from peginsert.study.statistics import (
    StudySummary,
    clopper_pearson,
    status_counts,
    summary_from_parts,
)
from peginsert.study.storage import (
    OUTPUT_COLUMNS,
    StudyStore,
    chunk_table,
    iter_chunks,
    read_manifest,
    status_codes,
)
from peginsert.study.tolerances import ToleranceSpec, check_spec_not_empty

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_SCHEDULER_TIMEOUT_S",
    "StudyInterrupted",
    "StudyResult",
    "evaluate_chunk",
    "run_study",
    "study_config",
]

#: Rows per chunk when none is given (and none is recorded in a directory being resumed).
DEFAULT_CHUNK_SIZE = 10_000
#: Seconds to wait for a Dask scheduler to answer before the study is refused.
DEFAULT_SCHEDULER_TIMEOUT_S = 10.0

Arrays = dict[str, NDArray[Any]]
ChunkResult = tuple[int, dict[str, NDArray[np.float64]], Arrays]


@dataclass(frozen=True)
class StudyResult(StudySummary):
    """The summary of a finished study (the fields of
    :class:`~peginsert.study.statistics.StudySummary`) and how it was run.

    Attributes
    ----------
    sampler : str
        The sampler.
    seed : int
        The root seed.
    config_hash : str
        Hex sha256 of the study's configuration (see :func:`study_config`).
    out_dir : str or None
        The directory holding the rows (:func:`~peginsert.study.storage.load_results`), or
        None when none was given (the rows were discarded after summarising).
    chunk_size : int
        Rows per chunk.
    chunks_evaluated : int
        Chunks evaluated by this call (fewer than all on a resume).
    chunks_redone : tuple of int
        Chunks found corrupt, foreign or missing on resume, and redone.
    elapsed_s : float
        Wall time of this call (s).
    """

    sampler: str
    seed: int
    config_hash: str
    out_dir: str | None
    chunk_size: int
    chunks_evaluated: int
    chunks_redone: tuple[int, ...]
    elapsed_s: float


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a study: the chunks finished are stored, the one in progress was
    abandoned, and the message says how to resume. A :class:`KeyboardInterrupt`, so a script
    stops as it would otherwise.

    Attributes
    ----------
    out_dir : str or None
        The study directory (None when no ``out_dir`` was given: nothing was kept).
    chunks_done, n_chunks : int
        Chunks stored, of all.
    """

    def __init__(self, out_dir: str | None, chunks_done: int, n_chunks: int) -> None:
        self.out_dir = out_dir
        self.chunks_done = chunks_done
        self.n_chunks = n_chunks
        if out_dir is None:
            how = "nothing was kept (no out_dir was given)"
        else:
            how = (
                f"the results so far are in {out_dir}; run_study(..., out_dir={out_dir!r}, resume=True) "
                "with the same arguments continues the study"
            )
        super().__init__(f"study interrupted with {chunks_done} of {n_chunks} chunks done: {how}")

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.out_dir, self.chunks_done, self.n_chunks))


def study_config(
    spec: ToleranceSpec, evaluator: object, *, sampler: str, seed: int, n: int
) -> tuple[dict[str, Any], str]:
    """The configuration that determines a study's rows, and its hash.

    Returns
    -------
    (dict, str)
        ``{"tolerances": ..., "extra": {...}}`` and the hex sha256 of its canonical JSON
        (:meth:`ToleranceSpec.config_hash`). ``extra`` holds the sampler, seed and n, the
        evaluator's configuration (:func:`~peginsert.study.evaluator.evaluator_config`), the
        status list, and the versions of peginsert and scipy (whose inverse CDFs and Sobol'
        scrambling make the inputs), so that a study is never resumed under different code.
    """
    extra = {
        "sampler": sampler,
        "seed": seed,
        "n": n,
        "sampling_algorithm": "peginsert.study.sampling/v1",
        "evaluator": evaluator_config(evaluator),
        "statuses": list(STUDY_STATUSES),
        "package_version": __version__,
        "scipy_version": str(scipy.__version__),
    }
    config = json.loads(canonical_json({"tolerances": spec.to_mapping(), "extra": extra}))
    return config, spec.config_hash(extra)


def evaluate_chunk(
    evaluator: Evaluator, spec: ToleranceSpec, sampler: Sampler, seed: int, n: int, start: int, stop: int
) -> tuple[dict[str, NDArray[np.float64]], Arrays]:
    """Sample rows ``start..stop-1`` of a study of ``n`` and evaluate them, with the rows' keys
    (:func:`~peginsert.study.sampling.case_keys`): the unit of work a thread or a Dask worker
    runs. Returns the inputs and the checked outputs."""
    inputs = sample_inputs(spec, sampler=sampler, seed=seed, n=n, start=start, stop=stop)
    keys = case_keys(seed, start, stop)
    outputs = check_outputs(evaluator.evaluate(inputs, case_keys=keys), stop - start, STUDY_STATUSES)
    return inputs, outputs


def _dask_task(
    chunk: int, evaluator: Evaluator, spec: ToleranceSpec, sampler: Sampler, seed: int, n: int, start: int, stop: int
) -> ChunkResult:
    inputs, outputs = evaluate_chunk(evaluator, spec, sampler, seed, n, start, stop)
    return chunk, inputs, outputs


def _check_count(field: str, value: Any, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ParameterError(field, value, "an integer >= 1" + (" or None" if allow_none else ""))
    return int(value)


def _is_address(value: Any) -> bool:
    return isinstance(value, str) and "://" in value


def _progress_bar(progress: bool, total: int, initial: int) -> Any:
    from tqdm import tqdm  # type: ignore[import-untyped, unused-ignore]

    disable = not progress or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
    return tqdm(total=total, initial=initial, unit="sample", desc="study", disable=disable, smoothing=0.05)


def run_study(
    spec: ToleranceSpec | Mapping[str, Any] | str | os.PathLike[str],
    evaluator: Evaluator,
    *,
    n: int,
    sampler: Sampler = "sobol",
    seed: int = 0,
    chunk_size: int | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    executor: Any = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    scheduler_timeout_s: float = DEFAULT_SCHEDULER_TIMEOUT_S,
    progress: bool = True,
    confidence: float = 0.95,
) -> StudyResult:
    """Run a Monte Carlo study of ``n`` sampled scenarios and summarise it.

    Parameters
    ----------
    spec : ToleranceSpec, mapping or path
        The tolerances (a TOML path or a mapping is read with :meth:`ToleranceSpec.coerce`).
    evaluator : Evaluator
        Evaluates chunks of scenarios (see :class:`~peginsert.study.evaluator.Evaluator`).
    n : int
        Number of samples.
    sampler : {"sobol", "lhs", "random"}, default "sobol"
        See :mod:`peginsert.study.sampling`.
    seed : int, default 0
        Root seed; every sample's inputs derive from it and the sample's index.
    chunk_size : int, optional
        Rows per chunk (evaluator call, Parquet file, unit of resumption). Default: the
        directory's on resume, else :data:`DEFAULT_CHUNK_SIZE`. The rows do not depend on it.
    out_dir : path, optional
        Directory for the Parquet chunks and ``manifest.json`` (see
        :mod:`peginsert.study.storage`); created if need be. It must be new or empty, unless
        ``resume``. Without it the rows go to a temporary directory that is deleted once the
        summary is computed.
    resume : bool, default False
        Continue the study held in ``out_dir``: its chunks are verified and only those missing,
        corrupt or foreign are evaluated. Refused if the directory holds a different study.
    executor : "local", "threads", "dask", a ``distributed.Client`` or a scheduler address
        ``"local"``: chunks one after another in this process (an evaluator that uses every
        core itself wants this). ``"threads"``: a pool of ``workers`` threads (the evaluator
        must be thread-safe and should release the GIL). ``"dask"`` (with ``scheduler`` or
        ``scheduler_file``), an address ``"tcp://HOST:PORT"`` or a ``Client``: Dask distributed
        tasks, each receiving the pickled evaluator, the specification and an index range.
    workers : int, optional
        Threads of the ``"threads"`` executor (default: the CPU count).
    scheduler, scheduler_file : str, optional
        Address or scheduler file of an existing Dask cluster to connect to.
    scheduler_timeout_s : float, default :data:`DEFAULT_SCHEDULER_TIMEOUT_S` (10 s)
        How long to wait for the scheduler to answer, in (0, 3600] s. An address where nothing
        listens, or where something other than a Dask scheduler answers, is refused within
        about this time.
    progress : bool, default True
        Show a tqdm progress bar (only when stderr is a terminal).
    confidence : float, default 0.95
        Level of the Clopper-Pearson intervals of the summary.

    Returns
    -------
    StudyResult
        The summary (see :mod:`peginsert.study.statistics` for the rows each statistic uses).

    Raises
    ------
    StudyInterrupted
        On Ctrl-C, after the chunks finished are stored; the message says how to resume.
    StudyDirectoryError
        ``out_dir`` holds another study, or this one without ``resume``.
    ParameterError, ConfigError
        An invalid argument or specification; on ``scheduler`` or ``scheduler_file``, a Dask
        scheduler that cannot be reached (checked before ``out_dir`` is touched).
    """
    t0 = time.monotonic()
    spec = ToleranceSpec.coerce(spec)
    sampler = check_sampler(sampler)
    seed = check_seed(seed)
    n_int = _check_count("n", n)
    assert n_int is not None
    chunk_size = _check_count("chunk_size", chunk_size, allow_none=True)
    workers = _check_count("workers", workers, allow_none=True)
    if not callable(getattr(evaluator, "evaluate", None)):
        raise ParameterError(
            "evaluator", type(evaluator).__name__, "an object with an evaluate(inputs, case_keys) method"
        )
    if resume and out_dir is None:
        raise ParameterError("resume", resume, "False when no out_dir is given (there is nothing to resume)")
    check_spec_not_empty(spec)
    clopper_pearson(0, 1, confidence)  # validates the level before the run rather than after
    # Validate the sampler's range and the evaluator's description before touching the disk.
    sample_inputs(spec, sampler=sampler, seed=seed, n=n_int, start=0, stop=0)
    config, config_hash = study_config(spec, evaluator, sampler=sampler, seed=seed, n=n_int)
    kind = _executor_kind(executor, scheduler, scheduler_file)
    client: Any = None
    own_client = False
    if kind == "dask":
        client, own_client = _dask_client(executor, scheduler, scheduler_file, evaluator, scheduler_timeout_s)

    tmp: tempfile.TemporaryDirectory[str] | None = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="peginsert-study-")
        directory = Path(tmp.name)
    else:
        directory = Path(out_dir)
    try:
        store = StudyStore.open(
            directory,
            config_hash=config_hash,
            config=config,
            seed=seed,
            sampler=sampler,
            n=n_int,
            chunk_size=chunk_size,
            quantities=spec.names,
            statuses=STUDY_STATUSES,
            resume=resume,
            default_chunk_size=DEFAULT_CHUNK_SIZE,
        )
        # Lazy: a study of 2**40 rows has 10**8 chunks, and the set-up must not hold them all.
        todo = _ChunksToDo(store)
        try:
            with _progress_bar(progress, n_int, store.rows_done()) as bar, ticking(bar):
                results = _results(
                    kind,
                    client,
                    workers,
                    todo,
                    store,
                    spec,
                    evaluator,
                    sampler,
                    seed,
                    n_int,
                )
                try:
                    _write_all(results, store, spec, config_hash, bar)
                finally:
                    results.close()
        except KeyboardInterrupt:
            store.close()
            raise StudyInterrupted(
                None if out_dir is None else str(directory), len(store.done), store.n_chunks
            ) from None
        except BaseException:
            store.close()
            raise
        store.close()
        summary = _summarize_directory(directory, confidence)
        return StudyResult(
            **{f: getattr(summary, f) for f in StudySummary.__dataclass_fields__},
            sampler=sampler,
            seed=seed,
            config_hash=config_hash,
            out_dir=None if out_dir is None else str(directory),
            chunk_size=store.chunk_size,
            chunks_evaluated=todo.count,
            chunks_redone=tuple(sorted(store.redone)),
            elapsed_s=time.monotonic() - t0,
        )
    finally:
        if tmp is not None:
            tmp.cleanup()
        if own_client:
            client.close()


class _ChunksToDo:
    """The chunks a run still has to evaluate, in order, generated as they are needed (memory
    O(chunks done), not O(chunks)); ``count`` is how many of them have been handed out."""

    def __init__(self, store: StudyStore) -> None:
        self._store = store
        self._done = frozenset(store.done)
        self.count = 0

    def __iter__(self) -> Iterator[int]:
        for chunk in range(self._store.n_chunks):
            if chunk not in self._done:
                self.count += 1
                yield chunk


def _write_all(
    results: Iterator[ChunkResult], store: StudyStore, spec: ToleranceSpec, config_hash: str, bar: Any
) -> None:
    for chunk, inputs, outputs in results:
        start, stop = store.chunk_range(chunk)
        table = chunk_table(
            start, inputs, outputs, quantities=spec.names, statuses=STUDY_STATUSES, config_hash=config_hash, chunk=chunk
        )
        store.write_chunk(chunk, table)
        bar.update(stop - start)


def _summarize_directory(directory: Path, confidence: float) -> StudySummary:
    """Summary from the stored rows in one pass over the chunks, keeping only the forces and
    cycle times each statistic uses (at most 16 bytes a row)."""
    statuses = tuple(read_manifest(directory)["statuses"])
    counts = dict.fromkeys(statuses, 0)
    n_captured = 0
    forces: list[NDArray[np.float64]] = []
    times: list[NDArray[np.float64]] = []
    inserted, diverged = statuses.index("inserted"), statuses.index("diverged")
    for table in iter_chunks(directory, OUTPUT_COLUMNS):
        codes = status_codes(table.column("status"), statuses)
        captured = table.column("captured").to_numpy()
        for s, k in status_counts(codes, statuses).items():
            counts[s] += k
        n_captured += int(captured.sum())
        forces.append(table.column("peak_force_n").to_numpy()[captured & (codes != diverged)])
        times.append(table.column("cycle_time_s").to_numpy()[codes == inserted])
    force = np.concatenate(forces) if forces else np.empty(0)
    del forces
    time_s = np.concatenate(times) if times else np.empty(0)
    del times
    return summary_from_parts(counts, n_captured, force, time_s, statuses=statuses, confidence=confidence)


# -- executors ---------------------------------------------------------------------------------


def _executor_kind(executor: Any, scheduler: Any, scheduler_file: Any) -> str:
    if scheduler is not None or scheduler_file is not None:
        if executor not in ("local", "dask"):
            raise ParameterError(
                "executor", executor, '"dask" (or the default) when scheduler or scheduler_file is given'
            )
        if scheduler is not None and scheduler_file is not None:
            raise ParameterError(
                "scheduler_file", str(scheduler_file), "None when scheduler is given (one or the other)"
            )
        return "dask"
    if executor in ("local", "threads"):
        return str(executor)
    if executor == "dask":
        raise ParameterError(
            "scheduler", None, 'an address ("tcp://HOST:PORT") or a scheduler_file for executor="dask"'
        )
    if _is_address(executor) or _is_client(executor):
        return "dask"
    raise ParameterError(
        "executor",
        executor,
        '"local", "threads", "dask", a distributed.Client or a scheduler address "tcp://HOST:PORT"',
    )


def _is_client(obj: Any) -> bool:
    return type(obj).__module__.startswith("distributed") and callable(getattr(obj, "submit", None))


def _results(
    kind: str,
    client: Any,
    workers: int | None,
    todo: Iterable[int],
    store: StudyStore,
    spec: ToleranceSpec,
    evaluator: Evaluator,
    sampler: Sampler,
    seed: int,
    n: int,
) -> Generator[ChunkResult, None, None]:
    ranges = store.chunk_range

    def task(chunk: int) -> ChunkResult:
        a, b = ranges(chunk)
        inputs, outputs = evaluate_chunk(evaluator, spec, sampler, seed, n, a, b)
        return chunk, inputs, outputs

    if kind == "local":
        return (task(c) for c in todo)
    if kind == "threads":
        return _threaded(task, todo, workers or os.cpu_count() or 1)
    return _dask(client, todo, ranges, spec, evaluator, sampler, seed, n)


def _threaded(
    task: Callable[[int], ChunkResult], todo: Iterable[int], workers: int
) -> Generator[ChunkResult, None, None]:
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="peginsert-study")
    pending: set[Future[ChunkResult]] = set()
    queue = iter(todo)
    try:
        for chunk in queue:
            pending.add(pool.submit(task, chunk))
            if len(pending) >= 2 * workers:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: f.result()[0]):
                yield future.result()
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(task, nxt))
    finally:
        for future in pending:
            future.cancel()
        pool.shutdown(wait=False, cancel_futures=True)


def _dask_client(
    executor: Any,
    scheduler: str | None,
    scheduler_file: str | os.PathLike[str] | None,
    evaluator: Evaluator,
    timeout_s: float,
) -> tuple[Any, bool]:
    """The Dask client of a study and whether the study owns it (then it closes it), checked
    before the study touches the disk: Dask installed, the evaluator picklable, and a Dask
    scheduler answering at the address within ``timeout_s`` (see :func:`_probe_scheduler`)."""
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) or not 0 < timeout_s <= 3600:
        raise ParameterError("scheduler_timeout_s", timeout_s, "a number of seconds in (0, 3600]")
    try:
        distributed: Any = importlib.import_module("distributed")
    except ImportError:  # pragma: no cover - depends on the environment
        raise ParameterError(
            "executor", executor, 'an installed Dask: pip install "peginsert[dask]" (dask[distributed])'
        ) from None
    try:
        pickle.dumps(evaluator)
    except Exception as e:  # noqa: BLE001
        raise ParameterError("evaluator", type(evaluator).__name__, f"a picklable object for Dask ({e})") from None
    if _is_client(executor):
        return executor, False
    if scheduler_file is not None:
        field, value = "scheduler_file", os.fspath(scheduler_file)
        address = _scheduler_file_address(value)
    else:
        field = "scheduler"
        value = address = str(scheduler if scheduler is not None else executor)
    problem = _probe_scheduler(address, float(timeout_s))
    if problem is None:
        try:
            client = distributed.Client(address, timeout=float(timeout_s))
        except (OSError, TimeoutError, ValueError) as e:
            problem = f"connecting failed: {e}"
        else:
            try:  # a scheduler without workers would leave the study waiting without end
                client.wait_for_workers(1, timeout=float(timeout_s))
                return client, True
            except (OSError, TimeoutError) as e:
                client.close()
                problem = f"the scheduler has no workers after {timeout_s:g} s ({type(e).__name__})"
    raise ParameterError(
        field, value, f"the address of a running Dask scheduler ({problem}; --scheduler-timeout sets the wait)"
    )


def _scheduler_file_address(path: str) -> str:
    """The address in a ``dask scheduler --scheduler-file`` file (Dask itself would wait for a
    missing file without end)."""
    what = "the JSON file a running `dask scheduler --scheduler-file` wrote"
    try:
        with open(path, encoding="utf-8") as f:
            address = json.load(f).get("address")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError) as e:
        raise ParameterError("scheduler_file", path, f"{what} ({type(e).__name__}: {e})") from None
    if not isinstance(address, str):
        raise ParameterError("scheduler_file", path, f"{what} (it has no string 'address')")
    return address


def _probe_scheduler(address: str, timeout_s: float) -> str | None:
    """None if a Dask scheduler answers an ``identity`` request at ``address`` within
    ``timeout_s``; else what went wrong. Each step is bounded: Dask's own connect waits without
    end when something that is not a scheduler (a web server, say) accepts the connection."""

    async def identity() -> Any:
        connect: Any = importlib.import_module("distributed.comm").connect

        comm = await connect(address, timeout=timeout_s)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    def run() -> Any:
        import asyncio

        return asyncio.run(asyncio.wait_for(identity(), timeout_s))

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="peginsert-dask-probe")
    try:
        reply = pool.submit(run).result(timeout=timeout_s + 5.0)
    except (TimeoutError, FuturesTimeout):
        return f"no answer within {timeout_s:g} s"
    except Exception as e:  # noqa: BLE001 - any failure of the probe is the address's
        return f"{type(e).__name__}: {e}" if str(e) else f"{type(e).__name__} within {timeout_s:g} s"
    finally:
        pool.shutdown(wait=False)
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        return f"what answers is not a Dask scheduler (it replied {str(reply)[:60]!r})"
    return None


def _dask(
    client: Any,
    todo: Iterable[int],
    ranges: Callable[[int], tuple[int, int]],
    spec: ToleranceSpec,
    evaluator: Evaluator,
    sampler: Sampler,
    seed: int,
    n: int,
) -> Generator[ChunkResult, None, None]:
    distributed: Any = importlib.import_module("distributed")
    nthreads = sum(client.nthreads().values()) or 1
    window = max(2, 2 * nthreads)
    queue = iter(todo)
    futures = distributed.as_completed()
    submitted: list[Any] = []

    def submit(chunk: int) -> None:
        a, b = ranges(chunk)
        f = client.submit(_dask_task, chunk, evaluator, spec, sampler, seed, n, a, b, pure=False)
        submitted.append(f)
        futures.add(f)

    for chunk in queue:
        submit(chunk)
        if len(submitted) >= window:
            break
    try:
        for future in futures:
            result: ChunkResult = future.result()
            future.release()
            yield result
            nxt = next(queue, None)
            if nxt is not None:
                submit(nxt)
    finally:
        pending = [f for f in submitted if not f.done()]
        if pending:
            client.cancel(pending)
