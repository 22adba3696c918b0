"""Many sessions, one pipeline, on Dask: sessions, the runner, resume, the summary.

Example
-------
>>> from pointshape.batch import run_batch
>>> res = run_batch("pipelines/tactile_shape.yaml",
...                 ["datasets/objects/*/recording.txt"],
...                 "outputs/study", workers=2,
...                 overrides=["read_tracker.units=cm"])  # doctest: +SKIP
>>> res.exit_status, res.counts()  # doctest: +SKIP
(0, {'ok': 7})
"""

from pointshape.batch.runner import (
    ALLOWED_FAILURES,
    BatchResult,
    Progress,
    SessionTask,
    is_complete,
    remove_partial_folders,
    run_batch,
    run_session,
)
from pointshape.batch.sessions import Session, discover_sessions, run_folder_name
from pointshape.batch.summary import match_truth, session_row, summary_csv, write_summary

__all__ = [
    "ALLOWED_FAILURES",
    "BatchResult",
    "Progress",
    "Session",
    "SessionTask",
    "discover_sessions",
    "is_complete",
    "match_truth",
    "remove_partial_folders",
    "run_batch",
    "run_folder_name",
    "run_session",
    "session_row",
    "summary_csv",
    "write_summary",
]
