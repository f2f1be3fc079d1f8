"""The compiled loops (the optional ``handdyn-native`` package, built from ``native/``), when they
are installed, built against this Pinocchio and not turned off (``HANDDYN_NATIVE=0``)."""

from __future__ import annotations

import functools
import os


def native_module():
    """``handdyn_native``, or None: then handdyn runs the same arithmetic in Python."""
    if os.environ.get("HANDDYN_NATIVE", "1") == "0":
        return None
    return _compatible_module()


@functools.cache
def _compatible_module():
    """Looked up once per process: reading the installed packages' metadata costs 0.1 ms a time."""
    try:
        import handdyn_native
    except ImportError:
        return None
    import pinocchio

    if getattr(handdyn_native, "PINOCCHIO_VERSION", None) != pinocchio.__version__:
        return None  # built against another Pinocchio: its model format may differ
    return handdyn_native
