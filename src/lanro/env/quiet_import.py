"""PyBullet without its banner: importing it prints "pybullet build time: ..." from C to standard
error, into every command's output (``--help`` included). The import runs with file descriptors 1 and 2
sent to /dev/null and the C library's buffers flushed before they are restored (an import error is an
exception, reported after that)."""

from __future__ import annotations

import ctypes
import importlib
import os
import sys
from types import ModuleType


def import_quietly(name: str) -> ModuleType:
    """``importlib.import_module(name)`` with whatever it prints from C dropped."""
    if name in sys.modules:
        return sys.modules[name]
    try:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        saved = [os.dup(1), os.dup(2)]
    except (OSError, ValueError, AttributeError):  # no usable standard streams: nothing to protect
        return importlib.import_module(name)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        module = importlib.import_module(name)
        ctypes.CDLL(None).fflush(None)  # what it printed may still sit in the C library's buffers
    finally:
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
    return module
