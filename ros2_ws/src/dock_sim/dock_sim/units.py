"""Moved to :mod:`dock_common.units`; this re-export keeps older imports working."""

from dock_common.units import *  # noqa: F403
