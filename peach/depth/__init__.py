"""Depth cameras: a virtual RGB-D sensor for test data, and the pipeline that turns depth
frames (rendered or recorded) into the context clouds a model reads.

The pipeline follows the real-world Trampoline preprocessing of the PEACH paper's appendix:
unprojection with the intrinsics, extrinsics from an ArUco board (OpenCV's
``solvePnPRansac``) or given, the scene's canonical frame, crop, 5 mm voxel downsampling,
removal of points with fewer than 20 neighbours within 15 mm, FPS to 2048, colour
segmentation of the ball and a fit of a sphere of known diameter, FPS to 1024.
See docs/real_world.md.
"""

from peach.depth.camera import DepthCamera, look_at_pose
from peach.depth.pipeline import PipelineConfig, process_frame, process_recording
from peach.depth.recording import Recording, read_recording, write_recording

__all__ = [
    "DepthCamera",
    "PipelineConfig",
    "Recording",
    "look_at_pose",
    "process_frame",
    "process_recording",
    "read_recording",
    "write_recording",
]
