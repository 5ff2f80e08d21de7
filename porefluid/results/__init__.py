"""Results: the HDF5 files (atomic writes, reading back), tables and figures.

Two views need no more than the file: :func:`porefluid.results.xdmf.write_xdmf`
(an XDMF sidecar for ParaView) and :func:`porefluid.results.xarray_view.open_result`
(an xarray DataTree; the optional extra ``[xarray]``, imported only when called).
"""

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
from .xdmf import write_xdmf

__all__ = ["Summary", "StoredResult", "atomic_path", "is_complete_result", "read_result", "write_result",
           "verify_result", "remove_stale_partials", "prepare_output_folder", "prepare_result_path",
           "ResultFileError", "OutputPathError", "ResultWriteError", "markdown_table", "text_table", "write_csv",
           "write_xdmf"]
