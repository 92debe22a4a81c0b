"""The CBF-QP safety filter: configuration, result, backends, single and batched solves."""

from .config import BACKEND_NAMES, FilterConfig
from .filter import CBFQPFilter
from .result import FilterResult, FilterStatus

__all__ = ["BACKEND_NAMES", "CBFQPFilter", "FilterConfig", "FilterResult", "FilterStatus"]
