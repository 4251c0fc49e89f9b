# The result protocol's public home; the implementation and its documentation (the
# module docstring, rebound below: the file layout is written down once) live in
# optform._results.
from ._results import (  # noqa: F401
    FORMAT,
    FORMAT_VERSION,
    ArraySpec,
    ResultRecord,
    __doc__,
    frozen,
    load_result,
    result_paths,
    to_json,
)

__all__ = ["FORMAT", "FORMAT_VERSION", "ArraySpec", "ResultRecord", "frozen", "load_result",
           "result_paths", "to_json"]
