"""``fbagen monitor``: decode the telemetry UART (a capture or a serial port) and measure it.

:mod:`.frames` decodes bytes into frames with the layout of :mod:`.design`
(read from the hardware's own description); :mod:`.analysis` measures them;
:mod:`.plots` draws them; :mod:`.port` reads a serial port.
"""

from .analysis import Analysis, RunningStats, analyse
from .design import capture_format_path, format_from_descriptions, hardware_format, load_format
from .frames import FrameFormat, Frames, StatusField, decode_frames

__all__ = ["Analysis", "RunningStats", "analyse", "capture_format_path",
           "format_from_descriptions", "hardware_format", "load_format", "FrameFormat", "Frames",
           "StatusField", "decode_frames"]
