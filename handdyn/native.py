"""The compiled loops (the optional ``handdyn-native`` package, built from ``native/``), when they
are installed, built against this Pinocchio and not turned off (``HANDDYN_NATIVE=0``)."""

from __future__ import annotations

import os


def native_module():
    """``handdyn_native``, or None: then handdyn runs the same arithmetic in Python."""
    if os.environ.get("HANDDYN_NATIVE", "1") == "0":
        return None
    try:
        import handdyn_native
    except ImportError:
        return None
    from importlib.metadata import PackageNotFoundError, version

    try:
        pinocchio = version("pin")
    except PackageNotFoundError:
        return None
    if getattr(handdyn_native, "PINOCCHIO_VERSION", None) != pinocchio:
        return None  # built against another Pinocchio: its model format may differ
    return handdyn_native
