"""The experiment report: the paper's claim tested with rliable, curves, anchors, tables.

``clipmotion report RUNS_DIR`` reads every run folder below ``RUNS_DIR`` (a folder with
``config.json`` and ``metrics.csv``), groups the runs by (task, reward) over seeds and
writes ``REPORT.md`` with PNG plots next to it:

* the probability of improvement of every reward over Metaworld's default reward, with a
  95% stratified-bootstrap interval: the one number that answers the paper's claim;
* per-task success-rate curves: mean over seeds and a 95% bootstrap interval of that mean
  (the paper's Figure 3), with the published TD-MPC2 and SAC evaluations as markers at
  their measured points (Metaworld v2, agent steps x 2 = environment samples), and a
  table against them where our evaluations fall on the same environment samples;
* samples to 80% success per (task, reward), counting the seeds that never get there;
* an aggregate over tasks: the interquartile mean (IQM) with stratified bootstrap
  intervals, and performance profiles.

All statistics come from ``rliable`` (Agarwal et al. 2021, "Deep RL at the Edge of the
Statistical Precipice"), whose stratified bootstrap needs the same seeds on every task:
an aggregate uses the seeds common to the reward's tasks and says how many runs it left out.

The package, one module per concern (each importing only those before it): ``runs``
(reading run folders into groups), ``style`` (labels, colours, sample counts as text),
``stats`` (every estimate), ``anchors`` (the published curves), ``plots`` and
``markdown`` (``write_report``).
"""

from clipmotion.experiments.report.anchors import ANCHOR_ALGOS, ANCHOR_LABEL, anchor_curve
from clipmotion.experiments.report.markdown import write_report
from clipmotion.experiments.report.plots import plot_aggregate, plot_curves, plot_profiles
from clipmotion.experiments.report.runs import (
    OPTIONAL_SPLIT,
    SUCCESS_METRICS,
    Curve,
    Group,
    ReportError,
    config_value,
    find_runs,
    load_groups,
    read_run,
    split_label,
)
from clipmotion.experiments.report.stats import (
    TAUS,
    THRESHOLD,
    Aggregate,
    GroupStats,
    Improvement,
    Profile,
    ScoreMatrix,
    TaskClaim,
    aggregate,
    bootstrap_mean_ci,
    group_stats,
    improvements,
    iqm,
    median_reach,
    probability_of_improvement,
    profiles,
    samples_to_reach,
    score_matrix,
    stratified_iqm_ci,
    task_claims,
)
from clipmotion.experiments.report.style import REWARD_COLOR, REWARD_LABEL, REWARD_MARKER, REWARD_ORDER

__all__ = [
    "ANCHOR_ALGOS",
    "ANCHOR_LABEL",
    "OPTIONAL_SPLIT",
    "REWARD_COLOR",
    "REWARD_LABEL",
    "REWARD_MARKER",
    "REWARD_ORDER",
    "SUCCESS_METRICS",
    "TAUS",
    "THRESHOLD",
    "Aggregate",
    "Curve",
    "Group",
    "GroupStats",
    "Improvement",
    "Profile",
    "ReportError",
    "ScoreMatrix",
    "TaskClaim",
    "aggregate",
    "anchor_curve",
    "bootstrap_mean_ci",
    "config_value",
    "find_runs",
    "group_stats",
    "improvements",
    "iqm",
    "load_groups",
    "median_reach",
    "plot_aggregate",
    "plot_curves",
    "plot_profiles",
    "probability_of_improvement",
    "profiles",
    "read_run",
    "samples_to_reach",
    "score_matrix",
    "split_label",
    "stratified_iqm_ci",
    "task_claims",
    "write_report",
]
