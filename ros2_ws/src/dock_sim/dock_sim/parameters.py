"""Moved to :mod:`dock_common.paper_tables`; this re-export keeps older imports working."""

from dock_common.paper_tables import *  # noqa: F403
