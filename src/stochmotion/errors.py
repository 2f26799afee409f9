"""Which failures the command lines (train.py, evaluate.py) report in one line, and which keep
their traceback.

A user error is a fault of the input or of the run itself: a malformed release, an unreachable
source, an existing output, a missing file, a NaN in training, or a ValueError that the
platform raises itself to say what it expected (a bad option, shapes that do not fit). Such an
error is printed as one `error: ...` line (train.py also records its traceback in
RUN_DIR/failure.json). Anything else, a ValueError raised inside torch or NumPy among them, is
a defect and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).parent  # as imported: src/stochmotion, baselines/ and metrics/ below it


def raised_here(error: BaseException) -> bool:
    """Whether `error` was raised by the platform's own code (its innermost frame is in the package)."""
    frame = error.__traceback__
    if frame is None:
        return False
    while frame.tb_next is not None:
        frame = frame.tb_next
    where = Path(frame.tb_frame.f_code.co_filename)
    roots = (_PACKAGE, _PACKAGE.resolve(), (_PACKAGE / "baselines").resolve(), (_PACKAGE / "metrics").resolve())
    return any(where.is_relative_to(root) or where.resolve().is_relative_to(root) for root in roots)


def user_error(error: BaseException) -> BaseException | None:
    """The error a command line reports in one line for `error` (see the module docstring), or None.

    Hydra wraps what a constructor raises during `instantiate` (a data module refusing its
    options, say): the wrapped error is the one judged, and reported.
    """
    # Here, not at the top: train.py and evaluate.py import this module before anything heavy, and
    # the error classes live in modules that import Hydra, numpy and Lightning.
    from hydra.errors import InstantiationException

    from stochmotion.data.readers import DataFormatError
    from stochmotion.data.sources import DataSourceError
    from stochmotion.project import ProjectRootError
    from stochmotion.training.callbacks import NonFiniteError

    if isinstance(error, InstantiationException) and error.__cause__ is not None:
        return user_error(error.__cause__)
    if isinstance(
        error, (DataFormatError, DataSourceError, FileExistsError, FileNotFoundError, NonFiniteError, ProjectRootError)
    ):
        return error
    return error if isinstance(error, ValueError) and raised_here(error) else None
