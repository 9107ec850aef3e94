"""Warp, imported once for the whole fast solver: quiet, and initialised without the C library's CUDA notice.

Every module of the fast solver takes `wp` from here, so that its log level is set before anything can
initialise Warp (its banner and module-load lines print to stdout, which `--json` keeps for one document).
"""

from __future__ import annotations

import os
import sys
import tempfile

from ...errors import SceneError

try:
    import warp as wp
except ImportError as err:  # pragma: no cover - the extra is part of the test install
    raise SceneError("the fast solver needs NVIDIA Warp, part of springmesh's install: pip install warp-lang") from err

if hasattr(wp, "LOG_WARNING"):  # Warp >= 1.12 logs by level; older releases had a single switch
    wp.config.log_level = wp.LOG_WARNING
else:  # pragma: no cover - older Warp
    wp.config.quiet = True

CUDA_NOTICE = "Could not find or load the NVIDIA CUDA driver"
"""What Warp's C library prints to stderr at start-up on a machine without a GPU driver. It is dropped:
`pick_device` warns in its own words when a CUDA device is asked for and none is there."""


def init():
    """Initialise Warp once; what its C library prints to stderr is passed on, except the CUDA notice."""
    if getattr(init, "done", False):
        return wp
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as capture:
        os.dup2(capture.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        text = capture.read().decode(errors="replace")
    kept = "".join(line for line in text.splitlines(keepends=True) if CUDA_NOTICE not in line)
    if kept:
        sys.stderr.write(kept)
    init.done = True
    return wp


__all__ = ["wp", "init", "CUDA_NOTICE"]
