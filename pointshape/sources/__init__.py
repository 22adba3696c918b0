"""Point sources: tactile (tracker recordings) and stereo (images).

Public names of the tactile source are re-exported here; the stereo source is imported
from ``pointshape.sources.stereo``.
"""

from pointshape.sources.tactile import contact_points, recording_to_cloud

__all__ = ["contact_points", "recording_to_cloud"]
