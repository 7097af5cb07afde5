"""Type stubs of the package epc (python/epc/__init__.py)."""
import numpy as np
import numpy.typing as npt

from ._core import Artifact as Artifact
from ._core import Database as Database
from ._core import EpcError as EpcError
from ._core import ParameterFormer as ParameterFormer
from ._core import QueryResult as QueryResult
from ._core import Reference as Reference
from ._core import QueryStatus as QueryStatus
from ._core import Table as Table
from ._core import Workspace as Workspace
from ._core import build as build
from ._core import experiment as experiment
from ._core import explore as explore
from ._core import load as load
from ._core import merge as merge
from ._core import report as report
from ._core import simulate as simulate
from ._core import validate as validate

def stack_parameters(
    db: Database,
    r: npt.ArrayLike,
    c: npt.ArrayLike,
    uref: npt.ArrayLike,
    gx: npt.ArrayLike,
    gu: npt.ArrayLike,
) -> npt.NDArray[np.float64]: ...
def witness_parameters(table: Table) -> npt.NDArray[np.float64]: ...
