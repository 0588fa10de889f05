"""Monte Carlo and worst-case studies of an insertion plan over a tolerance specification.

A study samples the quantities of a :class:`ToleranceSpec` (misalignment, part geometry,
friction, servo gain scales; see :data:`QUANTITIES`), evaluates the scenarios with an
:class:`Evaluator` (the batched closed-loop contact simulation), stores one row per sample as
Parquet chunks with a manifest (resumable after any crash), and summarises capture and success
probabilities with exact intervals and force and cycle-time percentiles. :func:`find_worst_case`
searches the tolerance box for the largest peak contact force.

The real evaluator is :class:`PlanEvaluator` (a plan verified per sample); a whole study as
``peginsert study`` runs it is a :class:`StudyConfig`, which :func:`run` runs end to end into a
:class:`StudyReport` (what the command prints), and :func:`find_robust_plans` designs,
per form of plan, the fastest inserting with a requested probability and judges each on parts
it was not designed on; where the study's rows are too few to certify the request (99.99 %),
:func:`estimate_failure` estimates each form's failure rate by importance sampling. :func:`contributors_of` says what to tighten: each varied quantity's
share of the peak force and of failure from a study's rows, the success by decile of the
leading ones, and the success if their spread were halved (:mod:`peginsert.study.what_if`).
The README has a worked example.
"""

from __future__ import annotations

from peginsert.study.config import StudyConfig
from peginsert.study.contributors import (
    DEFAULT_CONTRIBUTOR_SETTINGS,
    ContributorSettings,
    ContributorsResult,
    FailureRegion,
    contributors_of,
    find_contributors,
)
from peginsert.study.evaluator import (
    STUDY_STATUSES,
    Evaluator,
    EvaluatorError,
    check_outputs,
    evaluator_config,
)
from peginsert.study.plan_evaluator import PlanEvaluator
from peginsert.study.quantities import QUANTITIES, Quantity
from peginsert.study.rare import RARE_SETTINGS, FailureEstimate, PopulationSample, RareEventSettings, estimate_failure
from peginsert.study.robust import ROBUST_FORMS, RobustForms, RobustPlan, find_robust_plans
from peginsert.study.runner import (
    DEFAULT_CHUNK_SIZE,
    StudyInterrupted,
    StudyResult,
    evaluate_chunk,
    run_study,
    study_config,
)
from peginsert.study.sampling import SAMPLERS, Sampler, sample_inputs, sample_uniforms
from peginsert.study.statistics import (
    Percentiles,
    StudySummary,
    clopper_pearson,
    percentiles,
    status_counts,
    summarize,
    summary_from_parts,
)
from peginsert.study.storage import (
    StudyDirectoryError,
    StudyWarning,
    iter_chunks,
    load_results,
    read_column,
    read_manifest,
)
from peginsert.study.tolerances import Tolerance, ToleranceSpec
from peginsert.study.what_if import Change, ReweightedEstimate, apply_changes, parse_changes, reweighted_success
from peginsert.study.workflow import StudyReport, WhatIf, run
from peginsert.study.worst_case import (
    MISALIGNMENT_TYPES,
    Case,
    Outcome,
    WorstCaseResult,
    find_worst_case,
    replay,
)

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_CONTRIBUTOR_SETTINGS",
    "MISALIGNMENT_TYPES",
    "QUANTITIES",
    "RARE_SETTINGS",
    "SAMPLERS",
    "STUDY_STATUSES",
    "Case",
    "Change",
    "ContributorSettings",
    "ContributorsResult",
    "Evaluator",
    "EvaluatorError",
    "FailureEstimate",
    "FailureRegion",
    "Outcome",
    "Percentiles",
    "PlanEvaluator",
    "PopulationSample",
    "Quantity",
    "ROBUST_FORMS",
    "RareEventSettings",
    "RobustForms",
    "ReweightedEstimate",
    "RobustPlan",
    "Sampler",
    "StudyConfig",
    "StudyDirectoryError",
    "StudyInterrupted",
    "StudyReport",
    "StudyResult",
    "StudySummary",
    "StudyWarning",
    "Tolerance",
    "ToleranceSpec",
    "WhatIf",
    "WorstCaseResult",
    "apply_changes",
    "check_outputs",
    "clopper_pearson",
    "contributors_of",
    "evaluate_chunk",
    "estimate_failure",
    "evaluator_config",
    "find_contributors",
    "find_robust_plans",
    "find_worst_case",
    "iter_chunks",
    "load_results",
    "parse_changes",
    "percentiles",
    "read_column",
    "read_manifest",
    "replay",
    "reweighted_success",
    "run",
    "run_study",
    "sample_inputs",
    "sample_uniforms",
    "status_counts",
    "study_config",
    "summarize",
    "summary_from_parts",
]
