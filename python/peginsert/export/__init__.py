"""The plan out of the program: one plan in every file a command writes (the recommended form,
or the one ``--form`` names), as a JSON summary, a time-stamped CSV, an Adept V+ program and a
plan file (:mod:`peginsert.plan_file`).

:func:`chosen_of_plan` and :func:`chosen_of_study` pick the plan; :func:`vplus_text`,
:func:`write_motion_csv` and :meth:`~peginsert.plan_file.PlanFile.write` write it;
:func:`plan_to_dict` is ``peginsert plan --json``.
"""

from __future__ import annotations

from peginsert.export.csv import CSV_COLUMNS, MOTIONS, write_motion_csv, write_plan_csv
from peginsert.export.forms import Chosen, chosen_of_plan, chosen_of_study
from peginsert.export.header import header_lines
from peginsert.export.summary import finite_or_none, plan_to_dict, trigger_dict, write_plan_json
from peginsert.export.vplus import vplus_text

__all__ = [
    "CSV_COLUMNS",
    "MOTIONS",
    "Chosen",
    "chosen_of_plan",
    "chosen_of_study",
    "finite_or_none",
    "header_lines",
    "plan_to_dict",
    "trigger_dict",
    "vplus_text",
    "write_motion_csv",
    "write_plan_csv",
    "write_plan_json",
]
