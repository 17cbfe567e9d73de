"""Bad input as every console script reports it: one line naming the file and what is wrong,
and a non-zero exit (issue 35). ROS-free.

* :class:`InputError` ``(path, what)``: the error of one input (a bag, its metadata, a scenario,
  a model, a parameter file); ``str()`` is ``"<path>: <what>"``.
* :func:`summary` turns any exception into one line: YAML errors with their file, line and
  column; missing files; ``KeyError`` as a missing key; rcl's params-file errors with the
  file; otherwise the first line of the message (the cause's, when the message quotes a YAML
  error over several lines: a scenario error). The exception's type is named only when its
  message is empty.
* :func:`reading` ``(path)``: a context in which any exception becomes the ``InputError`` of
  ``path`` (a message that starts with the path or its file name loses that prefix).
* :func:`guarded` ``(prog, main, argv)``: runs a console script's ``main``; an exception is
  printed as ``"<prog>: error: <summary>"`` on stderr and gives exit code 1. ``SystemExit``
  (argparse) and ``KeyboardInterrupt`` pass.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys


class InputError(Exception):
    """One input that cannot be used: ``path`` and ``what`` is wrong with it."""

    def __init__(self, path, what: str):
        super().__init__(f"{os.fspath(path)}: {what}")
        self.path = os.fspath(path)
        self.what = what


def _yaml_line(exc) -> str | None:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None)
    if mark is None or problem is None:
        return None
    where = f"line {mark.line + 1}, column {mark.column + 1}"
    name = getattr(mark, "name", "") or ""
    if name and not name.startswith("<"):
        return f"{name}: not valid YAML: {problem} ({where})"
    return f"not valid YAML: {problem} ({where})"


_RCL_PARAMS = re.compile(r"Couldn't parse params file: '--params-file ([^']*)'\. Error: (.*?)"
                         r"(?:, at [^,]*\.c:\d+)*$")


def summary(exc: BaseException) -> str:
    """One line for ``exc`` (the rules above)."""
    if isinstance(exc, InputError):
        return str(exc)
    line = _yaml_line(exc)
    if line:
        return line
    cause = exc.__cause__ or exc.__context__
    if cause is not None and _yaml_line(cause) and "\n" in str(exc):
        return _yaml_line(cause)  # it quoted the YAML error over lines: the cause says it whole
    if isinstance(exc, (FileNotFoundError, IsADirectoryError, NotADirectoryError,
                        PermissionError)) and exc.filename:
        return f"{exc.filename}: {exc.strerror.lower() if exc.strerror else 'cannot read'}"
    if isinstance(exc, KeyError) and exc.args:
        return f"missing key {exc.args[0]!r}"
    text = " ".join(str(exc).split("\n", 1)[0].split())
    match = _RCL_PARAMS.search(str(exc).splitlines()[0]) if str(exc) else None
    if match:
        return f"{match.group(1)}: not a valid params file: {match.group(2)}"
    if text.startswith("failed to initialize rcl: "):
        text = text.removeprefix("failed to initialize rcl: ")
    return text or type(exc).__name__


@contextlib.contextmanager
def reading(path):
    """Any exception inside becomes ``InputError(path, ...)`` (kept when it names ``path``)."""
    try:
        yield
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - every failure of reading one input
        text, name = summary(exc), os.fspath(path)
        for prefix in (name + ": ", os.path.basename(name) + ": "):
            if text.startswith(prefix):  # said once is enough
                text = text[len(prefix):]
                break
        raise InputError(name, text) from exc


def guarded(prog: str, main, argv=None) -> int:
    """``main(argv)``; an exception becomes one line on stderr and exit code 1."""
    try:
        return main(argv) if argv is not None else main()
    except (SystemExit, KeyboardInterrupt):
        raise
    except Exception as exc:  # noqa: BLE001 - a console script's last word
        print(f"{prog}: error: {summary(exc)}", file=sys.stderr)
        return 1

