"""Collectors: one factory from one process to distributed runs."""

from .factory import KINDS, CollectorConfig, CollectorError, make_collector

__all__ = ["KINDS", "CollectorConfig", "CollectorError", "make_collector"]
