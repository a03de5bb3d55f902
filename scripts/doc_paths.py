"""Paths as the docs under docs/ print them: relative to the repository,
never a developer machine's absolute path. Shared by the report scripts."""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parent.parent

# System paths that are the same on every machine (commands in the docs).
_SYSTEM = ("/dev/", "/proc/", "/sys/", "/usr/", "/etc/", "/bin/")
_ABSOLUTE = re.compile(r"(?:^|(?<=[\s`'\"(\[]))/[A-Za-z0-9_.-]+/[A-Za-z0-9_./-]*")


def rel(path):
    """`path` relative to the repository when inside it, else its file name
    (a run file kept outside the repository, e.g. in /tmp)."""
    p = pathlib.Path(path).resolve()
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return p.name


def absolute_paths(text):
    """Absolute non-system paths in `text`, e.g. '/work/shared/data/x.bt'."""
    return [m.group(0) for m in _ABSOLUTE.finditer(text) if not m.group(0).startswith(_SYSTEM)]
