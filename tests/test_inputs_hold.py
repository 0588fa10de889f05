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
from peginsert.errors import ConfigError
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
    t = Tolerance.loguniform("contact_stiffness", 1e-300, 1e300)
    u = np.random.default_rng(5).random(2000)
    x = t.ppf(u)
    assert np.all(np.isfinite(x)) and x.min() >= 1e-300 and x.max() <= 1e300
    assert stats.kstest(np.log10(x), stats.uniform(-300, 600).cdf).pvalue > 0.01
    assert t.nominal == pytest.approx(1.0)
