"""Moved to :mod:`robot_placement.views.html_report`; this name keeps the documented import path working."""

from .views.html_report import *  # noqa: F403
