"""The dataset job's error: the job file is invalid (one line naming the file and the key, stage or camera)."""

from ..core.errors import WarpRtError


class JobError(WarpRtError):
    """The job file is invalid (names the file and the key, stage or camera)."""
