"""ssomotion: scene-aware human motion synthesis via unified scene semantic occupancy.

The library is GUI-free; the interactive debugger lives in the separate ``viewer`` package.
"""

__version__ = "0.1.0"
