"""Collectors: one factory from one process to distributed runs."""

from .factory import KINDS, CollectorConfig, make_collector

__all__ = ["KINDS", "CollectorConfig", "make_collector"]
