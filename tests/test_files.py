"""Files the commands read and write (peginsert.files; the CLI's exit codes): inputs must be
regular files, outputs are checked before any work and written atomically, ``--write-config``
does not replace a file without ``--force``, ``--resume`` needs a study, and an OS error is one
line with its own exit code."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from peginsert import cli
from peginsert.errors import ParameterError
from peginsert.files import atomic_output, check_input_file, check_output_file, write_text_atomic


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
