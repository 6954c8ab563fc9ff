"""Pickle support for the native ``VehicleParams`` (used by its ``__reduce__``)."""

from __future__ import annotations

from typing import Any

from flapmav_env._core import VehicleParams


def rebuild(fields: dict[str, Any]) -> VehicleParams:
    """Rebuild a ``VehicleParams`` from its field dict."""
    return VehicleParams(**fields)
