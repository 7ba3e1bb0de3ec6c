"""Moved to :mod:`dock_common.topics`; this re-export keeps older imports working."""

from dock_common.topics import *  # noqa: F403
