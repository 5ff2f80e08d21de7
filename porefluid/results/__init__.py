"""Results: the HDF5 files (atomic writes, reading back), tables and figures."""

from ..numerics.summary import Summary
from .files import (
           OutputPathError,
           ResultFileError,
           ResultWriteError,
           StoredResult,
           atomic_path,
           is_complete_result,
           prepare_output_folder,
           prepare_result_path,
           read_result,
           remove_stale_partials,
           verify_result,
           write_result,
)
from .tables import markdown_table, text_table, write_csv

__all__ = ["Summary", "StoredResult", "atomic_path", "is_complete_result", "read_result", "write_result",
           "verify_result", "remove_stale_partials", "prepare_output_folder", "prepare_result_path",
           "ResultFileError", "OutputPathError", "ResultWriteError", "markdown_table", "text_table", "write_csv"]
