"""Writes the example measurements in this directory: what a push test and a step test of an
Adept Cobra s600 whose servo gains differ from the library's would record.

The "measured" robot is the library's ``adept_cobra_s600`` with its gains scaled by
:data:`KP_FACTORS` and :data:`KD_FACTORS`; ``peginsert identify`` should recover them from
``push.csv`` and ``step.csv``, starting from the library's values (the README's example). The
noise is what a dial indicator or laser sensor (1 um, 10 urad) and a force gauge (0.5 N,
0.02 N m) give. ``python examples/identify/make_data.py [DIR]`` rewrites the files (default:
this directory); ``tests/test_examples.py`` checks they are exactly what this script writes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import peginsert as pg
from peginsert.identify import STATIC_COLUMNS, STEP_COLUMNS
from peginsert.robots import load_robot

#: The measured robot's gains, as multiples of the library's (Kp1, Kp2, Kp4) and (Kd1, Kd2, Kd4).
KP_FACTORS = (0.8, 1.2, 0.9)
KD_FACTORS = (1.25, 0.85, 1.1)
#: Four poses (theta1, theta2, theta4 in degrees) and four pushes (fx N, fy N, tz N m) at each.
PUSH_POSES_DEG = ((0.0, 90.0, -90.0), (30.0, 60.0, 0.0), (-20.0, 120.0, 45.0), (10.0, -75.0, 20.0))
PUSHES = ((50.0, 0.0, 0.0), (0.0, 50.0, 0.0), (0.0, 0.0, 2.0), (30.0, -30.0, 1.0))
#: Three step tests: a pose (degrees) and a step of force (N, N, N m) each, 300 samples at 1 kHz.
STEP_POSES_DEG = ((0.0, 90.0, -90.0), (30.0, 60.0, 0.0), (-20.0, 120.0, 45.0))
STEPS = ((40.0, 20.0, 1.0), (-20.0, 40.0, -1.5), (30.0, -30.0, 2.0))
RATE_HZ, SAMPLES = 1000.0, 300
#: Measurement noise (standard deviations): deflection (m, m, rad) and wrench (N, N, N m).
DEFLECTION_NOISE = (1e-6, 1e-6, 1e-5)
FORCE_NOISE = (0.5, 0.5, 0.02)
#: The step responses are simulated at this step (s), finer than the fit's model.
TRUE_DT = 2.5e-5
SEED = 2026


def measured_robot() -> pg.Scara:
    """The robot the example files were "measured" on."""
    prior = load_robot("adept_cobra_s600")
    return prior.replace(
        servo_stiffness=tuple(float(k * f) for k, f in zip(prior.servo_stiffness, KP_FACTORS)),
        servo_damping=tuple(float(k * f) for k, f in zip(prior.servo_damping, KD_FACTORS)),
    )


def _cell(v: object) -> str:
    return v if isinstance(v, str) else repr(float(v))  # type: ignore[arg-type]


def _write(path: Path, header: tuple[str, ...], rows: list[list[object]]) -> None:
    text = ",".join(header) + "\n" + "".join(",".join(_cell(v) for v in r) + "\n" for r in rows)
    path.write_text(text, encoding="utf-8")


def write_examples(directory: Path) -> tuple[Path, Path]:
    """Writes ``push.csv`` and ``step.csv`` into ``directory``; returns their paths."""
    robot, rng = measured_robot(), np.random.default_rng(SEED)
    push_rows: list[list[object]] = []
    for q in np.radians(PUSH_POSES_DEG):
        for w in np.array(PUSHES):
            d = robot.compliance_hand(q) @ w + rng.normal(0.0, DEFLECTION_NOISE)
            push_rows.append([*q, *(w + rng.normal(0.0, FORCE_NOISE)), *d])
    poses, steps = np.radians(STEP_POSES_DEG), np.array(STEPS)
    t = np.arange(SAMPLES) / RATE_HZ
    batch = pg.simulate_response_batch(robot, poses, steps, duration=float(t[-1]), dt=TRUE_DT)
    deflection = batch.deflection[:, np.round(t / TRUE_DT).astype(int)]
    step_rows: list[list[object]] = []
    for k, (q, w) in enumerate(zip(poses, steps)):
        for i in range(SAMPLES):
            step_rows.append(
                [
                    f"pose{k + 1}",
                    t[i],
                    *q,
                    *(w + rng.normal(0.0, FORCE_NOISE)),
                    *(deflection[k, i] + rng.normal(0.0, DEFLECTION_NOISE)),
                ]
            )
    push, step = directory / "push.csv", directory / "step.csv"
    _write(push, STATIC_COLUMNS, push_rows)
    _write(step, STEP_COLUMNS, step_rows)
    return push, step


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent
    for p in write_examples(out):
        print(f"wrote {p}")
