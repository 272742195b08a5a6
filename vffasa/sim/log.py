"""Run logs: one ``.npz`` file per run, with named arrays and JSON metadata.

A :class:`Run` holds every signal of a simulated run at the plant rate (time, true state,
references, virtual force, commanded and applied forces, allocation status, slips, step times) and
its metadata (robot, controller and allocator parameters, scenario, noise level, seed, package
versions, end status). It is written atomically — to a temporary file in the same directory, then
renamed — so an interrupted save never leaves a half-written log.
"""

from __future__ import annotations

import csv
import functools
import importlib.metadata as md
import io
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vffasa.errors import LogError, OutputPathError

__all__ = [
    "LOG_FORMAT",
    "Run",
    "atomic_write",
    "check_writable_directory",
    "check_writable_file",
    "current_umask",
    "package_versions",
]

#: Identifier stored in every log, bumped on incompatible changes.
LOG_FORMAT = "vffasa-run/1"

#: Arrays every log has.
REQUIRED = ("t", "q", "v", "x", "x_ref")


def atomic_write(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename.

    The file gets the mode a plain ``open(path, "w")`` would give it (0666 less the umask): the
    temporary file is created 0600, so its mode is set before the rename.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fchmod(fh.fileno(), 0o666 & ~current_umask())
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def current_umask() -> int:
    """The process's umask, read without changing it where the OS allows (Linux ``/proc``)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (not atomic, but brief)
    os.umask(mask)
    return mask


def check_writable_directory(path: str | Path, option: str = "output directory") -> None:
    """Check, before any work, that files can be created in the directory ``path``.

    ``path`` need not exist: its nearest existing ancestor must be a directory where a file can be
    created (tested by creating and removing one, so read-only mounts and ACLs count). Nothing
    is left behind.

    Raises:
        OutputPathError: ``path`` (or an ancestor) is a file, or the directory is not writable.
    """
    path = Path(path)
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise OutputPathError(f"{option} {path}: {probe} is not a directory")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".vffasa-write-test.", dir=probe)
    except OSError as exc:
        raise OutputPathError(
            f"{option} {path}: cannot create files in {probe}: {exc.strerror}"
        ) from None
    os.close(fd)
    os.unlink(tmp)


def check_writable_file(path: str | Path, option: str = "output file") -> None:
    """Check, before any work, that the file ``path`` can be written (see the directory check).

    Raises:
        OutputPathError: ``path`` is a directory, or its directory is not writable.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{option} {path} is a directory; expected a file name")
    check_writable_directory(path.parent, option)


def package_versions() -> dict[str, str]:
    """Versions of vffasa and the libraries a run depends on.

    Looked up once per process (the metadata scan costs ~20 ms, paid by every run otherwise).
    """
    return dict(_package_versions())


@functools.cache
def _package_versions() -> dict[str, str]:
    out = {}
    for name in ("vffasa", "pin", "proxsuite", "numpy", "scipy"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "unknown"
    return out


@dataclass
class Run:
    """A simulated run: arrays at the plant rate and metadata.

    Attributes:
        arrays: Named arrays; ``t`` (N,) [s], ``q`` (N, nq), ``v`` (N, nv), ``x`` and ``x_ref``
            (N, 6 + n_torso) paper-order true state and reference [rad, m], ``xd`` and ``xd_ref``
            their rates, ``u_hat`` (N, nv) and ``u_hat_paper`` (N, 6 + n_torso) virtual force,
            ``forces_cmd`` / ``forces`` (N, n_feet, 3) commanded / applied world foot forces [N],
            ``torques_cmd`` / ``torques`` (N, n_torso) [N m], ``status`` (N,) allocation status
            codes (see ``metadata["status_codes"]``), ``slip`` and ``stance`` (N, n_feet),
            ``anchors`` (N, n_feet, 3) world foot points [m], ``weights`` (N, n_feet + n_torso),
            ``step_time`` (N,) wall time of the control step [s] (NaN between control ticks).
        metadata: JSON-serializable description of the run.
    """

    arrays: dict[str, np.ndarray]
    metadata: dict[str, object] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.arrays[name]
        except KeyError:
            raise LogError(f"run log has no array {name!r}; it has {sorted(self.arrays)}") from None

    @property
    def t(self) -> np.ndarray:
        """Time [s]."""
        return self.arrays["t"]

    @property
    def status(self) -> str:
        """End status: "ok", "fell", "diverged" or "failed"."""
        return str(self.metadata.get("status", "ok"))

    @property
    def state_names(self) -> list[str]:
        """Names of the paper-order state."""
        return list(self.metadata.get("state_names", []))  # type: ignore[call-overload]

    @property
    def foot_names(self) -> list[str]:
        """Names of the feet."""
        return list(self.metadata.get("foot_names", []))  # type: ignore[call-overload]

    def window(self, t0: float, t1: float) -> np.ndarray:
        """Boolean mask of the samples with t0 ≤ t < t1."""
        return (self.t >= t0 - 1e-12) & (self.t < t1 - 1e-12)

    # -------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write the log to ``path`` (``.npz``) atomically; returns the path."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        buf = io.BytesIO()
        meta = {**self.metadata, "format": LOG_FORMAT}
        payload: dict[str, np.ndarray] = {"__metadata__": np.array(json.dumps(meta))}
        payload.update(self.arrays)
        np.savez_compressed(buf, **payload)  # type: ignore[arg-type]
        atomic_write(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path: str | Path) -> Run:
        """Read a log written by :meth:`save`.

        Raises:
            LogError: Missing file, not an npz, truncated, or not a vffasa log.
        """
        path = Path(path)
        if not path.is_file():
            raise LogError(f"run log not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as npz:
                if "__metadata__" not in npz.files:
                    raise LogError(f"{path} is not a vffasa run log (no metadata)")
                meta = json.loads(str(npz["__metadata__"]))
                arrays = {k: npz[k] for k in npz.files if k != "__metadata__"}
        except LogError:
            raise
        except (OSError, ValueError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as exc:
            raise LogError(f"cannot read run log {path}: {exc}") from exc
        if not str(meta.get("format", "")).startswith("vffasa-run/"):
            raise LogError(f"{path} is not a vffasa run log (format {meta.get('format')!r})")
        missing = [k for k in REQUIRED if k not in arrays]
        if missing:
            raise LogError(f"run log {path} lacks arrays {missing}")
        return cls(arrays, meta)

    def to_csv(self, path: str | Path) -> Path:
        """Export every array as columns of one CSV (one row per sample), atomically."""
        n = self.t.shape[0]
        columns: list[tuple[str, np.ndarray]] = []
        for name in sorted(self.arrays):
            arr = np.asarray(self.arrays[name])
            if arr.ndim == 0 or arr.shape[0] != n:
                continue
            flat = arr.reshape(n, -1)
            if flat.shape[1] == 1:
                columns.append((name, flat[:, 0]))
            else:
                for j in range(flat.shape[1]):
                    columns.append((f"{name}[{j}]", flat[:, j]))
        columns.sort(key=lambda c: (c[0] != "t", c[0]))
        out = io.StringIO()
        writer = csv.writer(out)
        writer.writerow([c[0] for c in columns])
        data = np.column_stack([c[1].astype(float) for c in columns])
        for row in data:
            writer.writerow([repr(float(x)) for x in row])
        path = Path(path)
        atomic_write(path, out.getvalue().encode())
        return path
