"""Files the commands read and write (peginsert.files; the CLI's exit codes): inputs must be
regular files, outputs are checked before any work and written atomically, ``--write-config``
does not replace a file without ``--force``, ``--resume`` needs a study, and an OS error is one
line with its own exit code."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

import pytest

from peginsert import cli
from peginsert.errors import ParameterError
from peginsert.files import atomic_output, check_input_file, check_output_file, write_bytes_atomic, write_text_atomic


def _leftovers(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


def test_a_failure_mid_write_leaves_the_old_file_and_no_partial_one(tmp_path: Path) -> None:
    target = tmp_path / "plan.csv"
    target.write_text("old\n", encoding="utf-8")
    with pytest.raises(RuntimeError), atomic_output(target) as f:
        f.write("half of the new")
        raise RuntimeError("the disk is full")
    assert target.read_text(encoding="utf-8") == "old\n" and _leftovers(tmp_path) == []
    write_text_atomic(target, "new\n")
    assert target.read_text(encoding="utf-8") == "new\n" and _leftovers(tmp_path) == []


def test_an_fsync_failure_in_the_cli_is_one_line_exit_3_and_the_old_file_stays(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "scenario.toml"
    out.write_text("# mine\n", encoding="utf-8")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    code = cli.main(["plan", "--write-config", str(out), "--force"])
    err = capsys.readouterr().err
    assert code == 3 and err.count("\n") == 1 and "No space left on device" in err and "Traceback" not in err
    assert out.read_text(encoding="utf-8") == "# mine\n" and _leftovers(tmp_path) == []


@pytest.mark.parametrize("command", ["plan", "study"])
def test_write_config_does_not_replace_a_file_without_force(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "config.toml"
    out.write_text("# my edits\n", encoding="utf-8")
    assert cli.main([command, "--write-config", str(out)]) == 2
    assert "--write-config" in capsys.readouterr().err and out.read_text(encoding="utf-8") == "# my edits\n"
    assert cli.main([command, "--write-config", str(out), "--force"]) == 0
    assert out.read_text(encoding="utf-8") != "# my edits\n" and _leftovers(tmp_path) == []


def test_an_input_that_is_not_a_regular_file_is_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, kind in ((fifo, "a FIFO"), (tmp_path, "a directory"), (tmp_path / "missing.toml", "an existing")):
        for argv in (
            ["plan", "--config", str(path)],
            ["study", "--config", str(path)],
            ["response", "--robot", str(path)],
        ):
            assert cli.main(argv) == 2, argv
            err = capsys.readouterr().err
            assert kind in err and argv[1] in err and "Traceback" not in err
    with pytest.raises(ParameterError) as e:
        check_input_file("--config", fifo)
    assert e.value.field == "--config"


def test_outputs_are_checked_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import peginsert.planner as planner

    def never(*_: object, **__: object) -> None:
        raise AssertionError("the plan ran before its outputs were checked")

    monkeypatch.setattr(planner, "plan_insertion", never)
    config = tmp_path / "s.toml"
    assert cli.main(["plan", "--write-config", str(config)]) == 0
    cases = [
        (["--csv", str(tmp_path / "no" / "plan.csv")], "--csv", "existing directory"),
        (["--vplus", str(tmp_path)], "--vplus", "not a directory"),
        (["--csv", str(config), "--config", str(config)], "--csv", "another file than the input"),
    ]
    for extra, flag, reason in cases:
        assert cli.main(["plan", *extra]) == 2, extra
        err = capsys.readouterr().err
        assert flag in err and reason in err
    assert check_output_file("--json", tmp_path / "x.json", inputs=[None]) == tmp_path / "x.json"


def test_resume_without_a_study_says_how_to_start_one(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    assert cli.main(["study", "--resume", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no study in" in err and "without --resume" in err and not out.exists()


@pytest.fixture(scope="module")
def small_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("study") / "rows"
    assert cli.main(["study", "--n", "32", "--out", str(out), "--no-worst-case", "--robust", "0", "--no-progress"]) == 0
    return out


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        (lambda m: m.pop("chunk_size"), "chunk_size missing"),
        (lambda m: m.update(chunk_size=0), "chunk_size = 0"),
        (lambda m: m.update(n="many"), "n = 'many'"),
        (None, "not UTF-8"),
    ],
)
def test_a_damaged_manifest_is_a_named_error(
    small_study: Path, tmp_path: Path, damage: object, reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    import json
    import shutil

    out = tmp_path / "rows"
    shutil.copytree(small_study, out)
    manifest = out / "manifest.json"
    if damage is None:
        manifest.write_bytes(b"\xff\xfe{not json")
    else:
        m = json.loads(manifest.read_text(encoding="utf-8"))
        damage(m)  # type: ignore[operator]
        manifest.write_text(json.dumps(m), encoding="utf-8")
    capsys.readouterr()
    code = cli.main(
        ["study", "--n", "32", "--out", str(out), "--resume", "--no-worst-case", "--robust", "0", "--no-progress"]
    )
    err = capsys.readouterr().err
    assert code == 2 and reason in err and "manifest.json" in err and "Traceback" not in err, err


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_a_new_output_takes_the_process_umask(tmp_path: Path, mask: int) -> None:
    """A file the package writes is created as ``open`` would create it (0o666 less the umask),
    not 0o600 as its temporary file was."""
    old = os.umask(mask)
    try:
        write_text_atomic(tmp_path / "new.toml", "x = 1\n")
        write_bytes_atomic(tmp_path / "new.bin", b"\x00")
    finally:
        os.umask(old)
    for name in ("new.toml", "new.bin"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~mask


def test_a_replaced_output_keeps_its_permissions(tmp_path: Path) -> None:
    """A shared file stays shared (and a private one private) when a command replaces it."""
    for mode in (0o664, 0o600, 0o644):
        path = tmp_path / f"shared-{mode:o}.csv"
        path.write_text("old\n")
        path.chmod(mode)
        with atomic_output(path) as f:
            f.write("new\n")
        assert path.read_text() == "new\n"
        assert stat.S_IMODE(path.stat().st_mode) == mode


def test_the_study_store_and_the_exports_share_one_atomic_writer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The study's chunks and manifest are written by the package's one writer: it fsyncs the
    directory after the rename (a failing directory fsync reaches the caller)."""
    import peginsert.files as files
    from peginsert.study import storage

    assert storage.write_bytes_atomic is files.write_bytes_atomic
    synced: list[str] = []
    monkeypatch.setattr(files, "fsync_directory", lambda d: synced.append(os.fspath(d)))
    files.write_bytes_atomic(tmp_path / "a.bin", b"abc")
    assert synced == [os.fspath(tmp_path)]
    assert (tmp_path / "a.bin").read_bytes() == b"abc"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


@pytest.mark.parametrize(
    ("command", "flag"),
    [
        ("plan", "--plot"),
        ("plan", "--csv"),
        ("plan", "--vplus"),
        ("plan", "--plan-out"),
        ("study", "--plot"),
        ("study", "--csv"),
        ("study", "--vplus"),
        ("study", "--plan-out"),
        ("response", "--plot"),
    ],
)
def test_no_output_replaces_a_file_without_force(
    command: str, flag: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every output of every command is refused, before any work, when the file exists and
    ``--force`` is not given; with ``--force`` the same path passes the check."""
    import peginsert.cli.common as common

    existing = tmp_path / ("out.png" if flag == "--plot" else "out.txt")
    existing.write_text("# my file\n", encoding="utf-8")
    assert cli.main([command, flag, str(existing)]) == 2
    err = capsys.readouterr().err
    assert flag in err and "--force" in err and existing.read_text(encoding="utf-8") == "# my file\n"
    checked: list[str] = []

    def stop_after_the_check(args: object, *a: object, **k: object) -> None:
        real(args, *a, **k)
        checked.append("ok")
        raise KeyboardInterrupt  # the check passed: stop before the work

    real = common.check_paths
    monkeypatch.setattr(cli, "check_paths", stop_after_the_check)
    assert cli.main([command, flag, str(existing), "--force"]) == 130
    assert checked == ["ok"]
