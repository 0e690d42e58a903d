"""Write files so that a crash never leaves a half file that looks valid.

Everything is written to a temporary file in the target folder and renamed over the
target only when complete (``os.replace`` is atomic on POSIX and Windows). A temporary's
name is hidden and carries its writer's process id, ``.<name>.<pid>~<random>.part``, so
that a command starting in a folder can remove what a killed writer left there
(:func:`remove_stale`) without touching the files another live writer is making.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

log = logging.getLogger(__name__)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    On an exception the temporary file is removed and ``path`` is left untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=_prefix(target), suffix=".part", dir=target.parent)
    tmp_path = Path(tmp)
    try:
        os.close(fd)
        yield tmp_path
        # mkstemp makes 0600 files; give the result the usual permissions (umask applied)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def temp_folder(target: str | os.PathLike) -> Path:
    """A new hidden temporary folder next to ``target``, named like :func:`atomic_path`'s
    files (for a writer that renames several files into place)."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=_prefix(target), suffix=".part", dir=target.parent))


def _prefix(target: Path) -> str:
    return f".{target.name}.{os.getpid()}~"


OWNER = re.compile(r"\.(\d+)~[^.~]*\.part$")


def _writer_alive(tmp: Path) -> bool:
    """Whether the process named in a temporary's name still runs on this machine (a
    name without one is from before names carried it: its writer has ended)."""
    m = OWNER.search(tmp.name)
    if not m:
        return False
    try:
        os.kill(int(m.group(1)), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process, or no process id of this machine's
    return True


def remove_stale(folder: str | os.PathLike, *, recursive: bool = True) -> list[Path]:
    """Delete the temporary files (and folders) a killed writer left in ``folder``
    (``.*.part``; with ``recursive``, also below it). Temporaries of a writer that still
    runs are kept. Returns what was removed."""
    import shutil

    found = Path(folder).rglob(".*.part") if recursive else Path(folder).glob(".*.part")
    gone = []
    for tmp in sorted(found, key=lambda p: -len(p.parts)):
        if _writer_alive(tmp):
            continue
        with contextlib.suppress(OSError):
            if tmp.is_dir():
                shutil.rmtree(tmp)
            else:
                tmp.unlink()
            gone.append(tmp)
    if gone:
        log.info("%s: removed %d temporary file(s) left by an interrupted writer", folder,
                 len(gone))
    return gone


def output_folder(folder: str | os.PathLike, *, recursive: bool = False) -> Path:
    """Make ``folder`` for a command's outputs and remove the temporaries an earlier,
    killed, command left in it (:func:`remove_stale`). Returns the folder's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    remove_stale(folder, recursive=recursive)
    return folder
