"""``peginsert response``: the arm's compliant response to a step wrench (the paper's Fig. 3)."""

from __future__ import annotations

import argparse
import json
import math
import re
from typing import Any

import numpy as np

from peginsert.cli.common import add_force_option, exit_codes_text
from peginsert.errors import ParameterError
from peginsert.response import simulate_response
from peginsert.robot import Scara

__all__ = ["DEFAULT_POSE_DEG", "DEFAULT_WRENCH", "add_parser", "run"]

#: The pose of ``peginsert response`` when none is given (deg): elbow bent 90 deg, tool yaw 0.
DEFAULT_POSE_DEG = (0.0, 90.0, -90.0)
#: The step wrench of ``peginsert response`` when none is given (N, N, N m), hand frame.
DEFAULT_WRENCH = (20.0, 0.0, 0.0)
#: The arguments of ``simulate_response`` that ``peginsert response`` options give (the pose in
#: radians, as the error's range is).
_RESPONSE_OPTIONS = {"q0": "--pose", "wrench": "--wrench", "duration": "--duration", "dt": "--dt"}


def add_parser(commands: Any) -> None:
    """Add ``response`` to the command line's subparsers."""
    p = commands.add_parser(
        "response",
        help="the robot's compliant response to a step wrench (the paper's Fig. 3)",
        description="Simulate the robot holding a pose under a step wrench at the tool, and "
        "print its modes, tool stiffness and deflection (peak, final, static). " + exit_codes_text(),
    )
    p.add_argument("--robot", metavar="FILE", help="robot TOML (default: the embedded Adept One)")
    p.add_argument(
        "--pose",
        nargs=3,
        type=float,
        metavar=("T1", "T2", "T4"),
        default=DEFAULT_POSE_DEG,
        help="joint angles held by the servo, in degrees (default: %(default)s)",
    )
    p.add_argument(
        "--wrench",
        nargs=3,
        type=float,
        metavar=("FX", "FY", "TZ"),
        default=DEFAULT_WRENCH,
        help="step wrench on the tool: N, N, N m (default: %(default)s)",
    )
    p.add_argument("--frame", choices=("hand", "base"), default="hand", help="frame of the wrench")
    p.add_argument("--duration", type=float, default=0.5, help="simulated time, s (default: 0.5)")
    p.add_argument("--dt", type=float, default=1e-4, help="RK4 step, s (default: 1e-4)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="FILE.png", help="draw the response (like the paper's Fig. 3)")
    add_force_option(p, "--plot")
    p.set_defaults(run=run)


def _load_robot(path: str | None) -> Scara:
    return Scara.adept_one() if path is None else Scara.from_toml(path)


def run(args: argparse.Namespace) -> int:
    """Run ``peginsert response``; returns the exit code."""
    robot = _load_robot(args.robot)
    q0 = np.radians(args.pose)
    wrench = np.asarray(args.wrench, dtype=float)
    try:
        res = simulate_response(robot, q0, wrench, duration=args.duration, dt=args.dt, wrench_frame=args.frame)
    except ParameterError as e:  # named as given: --pose[1], --dt
        head = re.split(r"[\[ ]", e.field, maxsplit=1)[0]
        if head not in _RESPONSE_OPTIONS:
            raise
        raise type(e)(_RESPONSE_OPTIONS[head] + e.field[len(head) :], e.value, e.allowed) from None
    freq, zeta = robot.natural_modes(q0)
    compliance = robot.compliance_hand(q0)
    static = compliance @ wrench if args.frame == "hand" else None
    summary: dict[str, Any] = {
        "robot": robot.name,
        "pose_deg": list(args.pose),
        "wrench": list(args.wrench),
        "wrench_frame": args.frame,
        "duration_s": res.t[-1],
        "dt_s": args.dt,
        "status": res.status.label,
        "natural_frequencies_hz": freq.tolist(),
        "damping_ratios": zeta.tolist(),
        "compliance_hand": compliance.tolist(),
        "peak_deflection": res.peak_deflection.tolist() if res.ok else None,
        "final_deflection": res.final_deflection.tolist() if res.ok else None,
        "static_deflection": static.tolist() if static is not None else None,
        "time_to_peak_s": _time_to_peak(res.t, res.deflection) if res.ok else None,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(_response_table(summary))
    if args.plot:
        from peginsert.plots import plot_response

        plot_response(res, args.plot, wrench=wrench, frame=args.frame, q0=q0)
    return 0 if res.ok else 1


def _time_to_peak(t: np.ndarray, deflection: np.ndarray) -> list[float]:
    return [float(t[int(np.argmax(np.abs(deflection[:, j])))]) for j in range(3)]


def _response_table(s: dict[str, Any]) -> str:
    pose = ", ".join(f"{v:g}" for v in s["pose_deg"])
    fx, fy, tz = s["wrench"]
    lines = [
        f"peginsert response: {s['robot']}",
        f"  pose (deg)     theta1, theta2, theta4 = {pose}",
        f"  step wrench    Fx = {fx:g} N, Fy = {fy:g} N, tau_z = {tz:g} N m ({s['wrench_frame']} frame)",
        f"  simulated      {s['duration_s']:g} s at dt = {s['dt_s']:g} s (RK4)    status: {s['status']}",
        "",
        "  mode        frequency (Hz)   damping ratio",
    ]
    for i, (f, z) in enumerate(zip(s["natural_frequencies_hz"], s["damping_ratios"]), 1):
        lines.append(f"  {i:<12}{f:>14.2f}   {z:>13.3f}")
    c = np.asarray(s["compliance_hand"])
    with np.errstate(divide="ignore"):  # a stretched arm (theta2 = 0) is rigid along itself: inf
        k_xy = 1e-3 / np.array([c[0, 0], c[1, 1]])
        k_yaw = 1.0 / c[2, 2]
    lines += [
        "",
        "  tool stiffness, hand frame (diagonal of the compliance inverted)",
        f"    x_H  {k_xy[0]:8.1f} N/mm      y_H  {k_xy[1]:8.1f} N/mm      yaw  {k_yaw:8.1f} N m/rad",
    ]
    if s["peak_deflection"] is not None:
        scale = (1e3, 1e3, 1e3)
        names = ("dx_H (mm)", "dy_H (mm)", "dphi (mrad)")
        lines += ["", "  deflection        peak        final       static (C_H F)   time to peak (s)"]
        static = s["static_deflection"] or [math.nan] * 3
        for j in range(3):
            lines.append(
                f"  {names[j]:<14}{s['peak_deflection'][j] * scale[j]:>8.4f}   {s['final_deflection'][j] * scale[j]:>10.4f}"
                f"   {static[j] * scale[j]:>14.4f}   {s['time_to_peak_s'][j]:>16.4f}"
            )
    else:
        lines += ["", f"  no deflection: the run ended with status {s['status']}"]
    return "\n".join(lines)
