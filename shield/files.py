"""Final files are written atomically: a temporary file in the same folder, renamed into place.

Arrays are stored as ``.npz`` archives without pickles (:func:`save_arrays`, :func:`load_arrays`):
the format of the shipped models and of the collected data, read without unpickling anything.
"""

from __future__ import annotations

import io
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

NPZ_STAMP = (1980, 1, 1, 0, 0, 0)  # the zip format's earliest date: the same arrays, the same bytes


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` so that readers see the old file or the whole
    new one, never a part; the folder is created when missing. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    handle, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as file:
            file.write(payload)
            file.flush()
            os.fsync(file.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's files are private; these are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def figure_png(fig, dpi: int = 110) -> bytes:
    """A matplotlib figure as PNG bytes (the figure is closed)."""
    import io

    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    plt.close(fig)
    return buffer.getvalue()


def save_arrays(
    path: str | Path, arrays: Mapping[str, np.ndarray], max_bytes: int | None = None
) -> Path:
    """Write ``arrays`` to ``path`` as a compressed ``.npz`` (in their order, no pickles, every
    entry dated :data:`NPZ_STAMP`, so the same arrays give the same bytes), atomically; returns
    the path. ``ValueError`` when the archive would be over ``max_bytes``."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for key, array in arrays.items():
            entry = zipfile.ZipInfo(f"{key}.npy", date_time=NPZ_STAMP)
            entry.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(entry, "w", force_zip64=True) as file:
                np.lib.format.write_array(file, np.asarray(array), allow_pickle=False)
    data = buffer.getvalue()
    if max_bytes is not None and len(data) > max_bytes:
        raise ValueError(f"the arrays take {len(data)} bytes, more than {max_bytes}")
    return atomic_write(path, data)


def load_arrays(path: str | Path, max_bytes: int | None = None) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` at ``path``, loaded with ``allow_pickle=False``.

    Raises:
        FileNotFoundError: there is no file at ``path``.
        ValueError: the file is over ``max_bytes``, is not an ``.npz`` archive (one ``.npy``
            array, or not numpy's at all), or holds an array that would need unpickling (the
            message names the entry; it does not name the file, which the caller adds).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no file at {path}")
    size = path.stat().st_size
    if max_bytes is not None and size > max_bytes:
        raise ValueError(f"{size} bytes, larger than {max_bytes}")
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"not an .npz of plain arrays ({exc})") from exc
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise ValueError("one .npy array, not an .npz archive of plain arrays")
    with archive:
        arrays = {}
        for key in archive.files:
            try:
                arrays[key] = archive[key]
            except ValueError as exc:  # an object array, which would need unpickling
                raise ValueError(f"{key!r} does not load without pickle ({exc})") from exc
    return arrays
