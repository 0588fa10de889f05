"""Dask distributed executor: a LocalCluster of two worker processes gives the local run's table."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from study_double import ClosedFormEvaluator, assert_tables_identical, example_spec

from peginsert.study import load_results, run_study

distributed = pytest.importorskip("distributed")

N, CHUNK = 700, 60


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    ) as c:
        yield c


def _local(out: Path, sampler: str) -> Any:
    return run_study(
        example_spec(),
        ClosedFormEvaluator(),
        n=N,
        chunk_size=CHUNK,
        sampler=sampler,
        seed=5,
        out_dir=out,
        progress=False,
    )


@pytest.mark.parametrize("sampler", ["sobol", "lhs", "random"])
def test_dask_client_equals_local(cluster: Any, tmp_path: Path, sampler: str) -> None:
    local = _local(tmp_path / "local", sampler)
    with distributed.Client(cluster) as client, distributed.get_task_stream(client) as stream:
        dask = run_study(
            example_spec(),
            ClosedFormEvaluator(),
            n=N,
            chunk_size=CHUNK,
            sampler=sampler,
            seed=5,
            out_dir=tmp_path / "dask",
            executor=client,
            progress=False,
        )
    # The chunks ran on the cluster, and both workers took part.
    _ran_on_the_cluster(stream, cluster, -(-N // CHUNK))
    assert dask.config_hash == local.config_hash and dask.counts == local.counts
    assert_tables_identical(load_results(tmp_path / "dask"), load_results(tmp_path / "local"))


def _ran_on_the_cluster(stream: Any, cluster: Any, chunks: int, *, both: bool = True) -> None:
    """At least one task per chunk was computed on the cluster's workers (with ``both``, on each
    of the two: a study of many chunks spreads over them)."""
    workers = {task["worker"] for task in stream.data}
    assert len(stream.data) >= chunks, len(stream.data)
    assert workers <= set(cluster.scheduler_info["workers"]) and workers, workers
    if both:
        assert len(workers) == 2, workers


def test_dask_by_address_and_scheduler_file(cluster: Any, tmp_path: Path) -> None:
    _local(tmp_path / "local", "sobol")
    reference = load_results(tmp_path / "local")
    run_study(
        example_spec(),
        ClosedFormEvaluator(),
        n=N,
        chunk_size=CHUNK,
        seed=5,
        out_dir=tmp_path / "addr",
        executor=cluster.scheduler_address,
        progress=False,
    )
    assert_tables_identical(load_results(tmp_path / "addr"), reference)
    scheduler_file = tmp_path / "scheduler.json"
    # What `dask scheduler --scheduler-file` writes (Client.write_scheduler_file fails on some
    # versions: its scheduler_info() has tuple keys that JSON cannot encode).
    scheduler_file.write_text(json.dumps({"type": "Scheduler", "address": cluster.scheduler_address}))
    run_study(
        example_spec(),
        ClosedFormEvaluator(),
        n=N,
        chunk_size=CHUNK,
        seed=5,
        out_dir=tmp_path / "file",
        scheduler_file=scheduler_file,
        progress=False,
    )
    assert_tables_identical(load_results(tmp_path / "file"), reference)


def test_dask_resume_of_a_partial_local_run(cluster: Any, tmp_path: Path) -> None:
    out = tmp_path / "mixed"
    _local(tmp_path / "local", "random")
    _local(out, "random")

    manifest = json.loads((out / "manifest.json").read_text())
    manifest["chunks"] = manifest["chunks"][::2]
    (out / "manifest.json").write_text(json.dumps(manifest))
    result = run_study(
        example_spec(),
        ClosedFormEvaluator(),
        n=N,
        chunk_size=CHUNK,
        sampler="random",
        seed=5,
        out_dir=out,
        resume=True,
        scheduler=cluster.scheduler_address,
        progress=False,
    )
    assert result.chunks_evaluated == len(range(1, -(-N // CHUNK), 2))
    assert_tables_identical(load_results(out), load_results(tmp_path / "local"))


def _closed_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens once the socket is closed


@pytest.mark.parametrize("where", ["scheduler", "scheduler_file", "dead scheduler_file"])
def test_an_unreachable_scheduler_is_refused_before_the_disk_is_touched(tmp_path: Path, where: str) -> None:
    import dask

    from peginsert.errors import ParameterError

    address = f"tcp://127.0.0.1:{_closed_port()}"
    kwargs: dict[str, Any] = {"scheduler": address}
    if where != "scheduler":
        path = tmp_path / "scheduler.json"
        if where == "dead scheduler_file":
            path.write_text(json.dumps({"type": "Scheduler", "address": address}))
        kwargs = {"scheduler_file": path}
    field = "scheduler_file" if where != "scheduler" else "scheduler"
    out = tmp_path / "s"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}), pytest.raises(ParameterError) as e:
        # A missing scheduler file used to hang: Dask waits for it to appear.
        run_study(
            example_spec(), ClosedFormEvaluator(), n=N, out_dir=out, progress=False, scheduler_timeout_s=1.0, **kwargs
        )
    assert e.value.field == field and str(kwargs[field]) in str(e.value)
    assert not out.exists()


def test_dask_with_the_wrist_sensor_equals_local(cluster: Any, tmp_path: Path) -> None:
    """A touch-triggered plan whose noise decides some detections: the rows' keys come from the
    seed and the index, so the workers give the local table bit for bit."""
    from peginsert.planner import plan_insertion
    from peginsert.scenario import Scenario
    from peginsert.sensor import WristSensor
    from peginsert.study import PlanEvaluator, Tolerance, ToleranceSpec

    s = Scenario.default().replace(sensor=WristSensor(noise_n=7.9, threshold_n=40.0))
    evaluator = PlanEvaluator.from_plan(plan_insertion(s, baseline=False))
    spec = ToleranceSpec([Tolerance.normal("dz", 0.0, 3e-5), Tolerance.uniform("friction", 0.08, 0.15)])
    kw: dict[str, Any] = {"n": 96, "chunk_size": 40, "seed": 3, "progress": False}
    run_study(spec, evaluator, out_dir=tmp_path / "local", **kw)
    with distributed.Client(cluster) as client, distributed.get_task_stream(client) as stream:
        run_study(spec, evaluator, out_dir=tmp_path / "dask", executor=client, **kw)
    _ran_on_the_cluster(stream, cluster, -(-kw["n"] // kw["chunk_size"]), both=False)
    assert_tables_identical(load_results(tmp_path / "dask"), load_results(tmp_path / "local"))


class _NotAScheduler:
    """A TCP server that accepts and answers like a web server: Dask's own connect used to wait
    on it without end."""

    def __init__(self) -> None:
        import socket
        import threading

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.conns: list[Any] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            try:
                conn.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
            except OSError:
                pass

    def close(self) -> None:
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("what", ["a web server", "nothing", "a scheduler without workers"])
def test_a_scheduler_that_does_not_answer_is_refused_within_the_timeout(tmp_path: Path, what: str) -> None:
    import time

    from peginsert.errors import ParameterError

    server: Any = None
    if what == "a web server":
        server = _NotAScheduler()
        address = server.address
    elif what == "nothing":
        address = f"tcp://127.0.0.1:{_closed_port()}"
    else:
        server = distributed.LocalCluster(n_workers=0, dashboard_address=None, silence_logs=40)
        address = server.scheduler_address
    t0 = time.monotonic()
    try:
        with pytest.raises(ParameterError) as e:
            run_study(
                example_spec(),
                ClosedFormEvaluator(),
                n=N,
                scheduler=address,
                scheduler_timeout_s=1.0,
                out_dir=tmp_path / "s",
                progress=False,
            )
    finally:
        elapsed = time.monotonic() - t0
        if server is not None:
            server.close()
    assert e.value.field == "scheduler" and address in str(e.value)
    assert elapsed < 1.0 + 6.0, f"refused after {elapsed:.1f} s with a 1 s timeout"
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("timeout", [0, -1, 1e4, float("nan"), True, "10"])
def test_the_scheduler_timeout_is_checked(timeout: Any) -> None:
    from peginsert.errors import ParameterError

    with pytest.raises(ParameterError) as e:
        run_study(
            example_spec(),
            ClosedFormEvaluator(),
            n=N,
            scheduler="tcp://127.0.0.1:1",
            scheduler_timeout_s=timeout,
            progress=False,
        )
    assert e.value.field == "scheduler_timeout_s" and "(0, 3600]" in str(e.value)
