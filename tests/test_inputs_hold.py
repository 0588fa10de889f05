"""Inputs that used to be read forever or sampled wrongly (issue 24): every TOML a user names
(scenario, study, robot, servo) is read only if it is a regular file, up to a size; a
log-uniform tolerance samples its whole range even where the bounds' ratio overflows."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from peginsert._toml import read_toml
from peginsert.errors import ConfigError, ParameterError
from peginsert.files import MAX_INPUT_BYTES
from peginsert.scenario import Scenario
from peginsert.study import Tolerance


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_not_waited_on(tmp_path: Path) -> None:
    """In a child process with a deadline: reading a FIFO nobody writes would block forever."""
    fifo = tmp_path / "robot.toml"
    os.mkfifo(fifo)
    code = (
        "import sys\nfrom peginsert.errors import ConfigError\nfrom peginsert.scenario import Scenario\n"
        f"try:\n    Scenario.from_mapping({{'robot': {str(fifo)!r}}})\nexcept ConfigError as e:\n"
        "    print(e)\n    sys.exit(0)\nsys.exit(1)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "this is a FIFO" in out.stdout and str(fifo) in out.stdout


def test_a_device_and_a_directory_are_refused_naming_the_file(tmp_path: Path) -> None:
    for path, kind in (("/dev/zero", "a device"), (str(tmp_path), "a directory")):
        with pytest.raises(ConfigError) as e:
            read_toml(path, "robot")
        assert kind in str(e.value) and path in str(e.value)
    with pytest.raises(ConfigError, match="a device"):
        Scenario.from_mapping({"robot": "/dev/zero"})


def test_a_file_over_the_size_cap_is_refused(tmp_path: Path) -> None:
    big = tmp_path / "scenario.toml"
    with open(big, "wb") as f:
        f.truncate(MAX_INPUT_BYTES + 1)  # sparse: no disk used
    with pytest.raises(ConfigError, match=f"at most {MAX_INPUT_BYTES} bytes"):
        read_toml(big, "scenario")


def test_loguniform_bounds_whose_ratio_overflows_sample_their_whole_range() -> None:
    """Bounds 1e-300 and 1e300: hi / lo is inf; the samples are log-uniform over 600 decades, not
    every one at the upper bound."""
    t = Tolerance.loguniform("contact_damping", 1e-300, 1e300)
    u = np.random.default_rng(5).random(2000)
    x = t.ppf(u)
    assert np.all(np.isfinite(x)) and x.min() >= 1e-300 and x.max() <= 1e300
    assert stats.kstest(np.log10(x), stats.uniform(-300, 600).cdf).pvalue > 0.01
    assert t.nominal == pytest.approx(1.0)


def test_a_guard_speed_too_slow_to_finish_is_refused_with_the_time_it_would_take(tmp_path: Path) -> None:
    """``guard_speed = 1e-6`` used to run silently past a minute: every touch-triggered case
    simulates its guarded descent, here 500 s over the 0.5 mm standoff. It is refused by name,
    with the slowest allowed (the standoff over MAX_GUARD_DESCENT_S) and the time it would take;
    the slowest itself is accepted."""
    from peginsert.scenario import MAX_GUARD_DESCENT_S
    from peginsert.sensor import WristSensor

    sensed = Scenario.default().replace(sensor=WristSensor())
    slowest = sensed.standoff / MAX_GUARD_DESCENT_S
    assert sensed.replace(guard_speed=slowest).guard_speed == slowest
    with pytest.raises(ParameterError) as e:
        sensed.replace(guard_speed=1e-6)
    assert e.value.field == "guard_speed" and f"in [{slowest:g}, " in e.value.allowed
    assert "would take 500 s of simulated motion in every case" in e.value.allowed
    path = tmp_path / "slow.toml"
    path.write_text(
        sensed.replace(guard_speed=slowest).to_toml().replace(f"guard_speed = {slowest!r}", "guard_speed = 1e-6")
    )
    with pytest.raises(ParameterError) as c:
        Scenario.from_toml(path)
    assert c.value.field == "motion.guard_speed" and c.value.source == str(path)


def test_a_guard_speed_without_a_sensor_is_refused_not_ignored(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A guard speed is the touch-triggered descent's: without a sensor nothing uses it, and it
    used to be accepted and ignored. ``peginsert plan`` refuses it naming the file's key before
    any work, as do ``plan_insertion`` and a study with no sensor (the default study's has one,
    and uses it)."""
    from peginsert.cli import main
    from peginsert.planner import plan_insertion
    from peginsert.study import StudyConfig

    guarded = Scenario.default().replace(guard_speed=1e-3)  # a scenario may hold it (a study's sensor uses it)
    path = tmp_path / "guarded.toml"
    path.write_text(guarded.to_toml())
    assert main(["plan", "--config", str(path), "--no-progress", "--no-baseline"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: motion.guard_speed = 0.001 is invalid: expected absent without a sensor" in err
    with pytest.raises(ParameterError, match="absent without a sensor"):
        plan_insertion(guarded)
    with pytest.raises(ParameterError) as e:
        StudyConfig.default().replace(scenario=guarded, sensor=None)
    assert e.value.field == "motion.guard_speed"
    assert StudyConfig.default().replace(scenario=guarded).scenario.guard_speed == 1e-3
