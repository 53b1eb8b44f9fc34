"""Measuring the robot from video (OpenCV, the ``video`` extra): calibration to tank metres,
tracking of the body and its markers, the simulator's metrics of the track, and synthetic tank
videos of simulated rollouts with known truth."""

from .calibration import Calibration, from_checkerboard, from_corners, from_two_points, read_calibration
from .metrics import summary, track_metrics
from .synthetic import sidecar, write_tank_video
from .tracker import Track, track_video
from .video import open_video

__all__ = ["Calibration", "Track", "from_checkerboard", "from_corners", "from_two_points", "open_video", "read_calibration",
           "sidecar", "summary", "track_metrics", "track_video", "write_tank_video"]
