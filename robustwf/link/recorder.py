"""Recording every exchange of the link to a NetCDF time series, appended as it goes.

The file is created when the recorder starts, with an unlimited ``step`` dimension. The recorder
keeps only the rows not yet written in memory; a background thread appends them every
``flush_interval_s`` (open, resize, write the new rows, close, ``fsync``), so both memory and
the cost of one flush depend on the rows since the last flush, not on the length of the run.
Between flushes the file is closed and consistent: killing the process loses at most the last
flush interval (a kill during the few milliseconds of a flush may damage that last write). The
attribute ``complete`` is ``0`` until :meth:`ExchangeRecorder.close` sets it to ``1``;
``end_reason`` says why it closed. A partial recording never looks complete.

The recorder refuses, before anything is served: a folder, a file in a missing folder, a file
that cannot be created, an existing file unless ``mode`` is ``"overwrite"`` or ``"append"``
(appending needs a recording of the same layout and farm), and a file another recorder is
writing (an exclusive ``fcntl`` lock on ``NAME.lock``, removed at close).

Layout of the file (engine ``h5netcdf``), dimensions ``step`` (one per request, unlimited) and
``turbine``:

``wall_time`` (step) [s since 1970-01-01 UTC], ``time`` (step) simulation time [s] (NaN if
the request could not be decoded), ``measured_<field>`` (step, turbine) per layout input (NaN
when rejected), ``setpoint_yaw_deg``, ``setpoint_yaw_compass_deg``, ``setpoint_pitch_deg`` and,
if any were sent, ``setpoint_generator_torque_Nm`` (step, turbine) — what went out in the
reply; ``setpoint_wind_direction_deg`` (step); flags ``held``, ``rejected`` (a
:class:`~robustwf.link.protocol.RejectReason` code), ``controller_late``,
``controller_error``; ``latency_s`` (step) time from receiving the request to the reply
being ready [s] and ``request_bytes``. A ROSCO recording (``per_turbine``) holds one row per
turbine call: only that turbine's ``measured_<field>`` are set, and ``caller_turbine`` (step,
the turbine's index, -1 if unknown) and ``i_status`` (step, ROSCO's ``iStatus``) say whose call it
was.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import logging
import os
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5netcdf
import numpy as np

from robustwf.conventions import compass_from_yaw
from robustwf.errors import InputError, check_range
from robustwf.link.controller import Setpoints
from robustwf.link.protocol import FieldLayout, RejectReason, get_layout

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["RECORD_MODES", "ExchangeRecord", "ExchangeRecorder", "open_record"]

logger = logging.getLogger(__name__)

ENGINE = "h5netcdf"


@dataclass(frozen=True, slots=True, eq=False)
class ExchangeRecord:
    """One request and its reply.

    Parameters
    ----------
    wall_time_s
        When the request arrived [s since 1970-01-01 UTC].
    time_s
        Simulation time of the request [s]; NaN if it could not be decoded.
    values_tm
        Decoded request values, shape ``(n_turbines, n_inputs)``; ``None`` if rejected.
    setpoints
        The setpoints the reply carried.
    rejected
        :class:`~robustwf.link.protocol.RejectReason` of the request (0: accepted).
    held
        Whether the reply repeated setpoints not computed for this request.
    controller_late
        Whether a controller update was still running when the reply went out.
    controller_error
        Whether a controller update raised or returned invalid setpoints during this request.
    latency_s
        Time from receiving the request to the reply being ready [s].
    request_bytes
        Size of the request [bytes].
    turbine
        Index of the calling turbine (ROSCO: one turbine per request); -1 if not known.
    status
        ROSCO's ``iStatus`` of the request (0 first, 1 running, -1 last call).
    """

    wall_time_s: float
    time_s: float
    values_tm: np.ndarray | None
    setpoints: Setpoints
    rejected: int
    held: bool
    controller_late: bool
    controller_error: bool
    latency_s: float
    request_bytes: int
    turbine: int = -1
    status: int = 0


_FLAG_VARS = ("held", "controller_late", "controller_error")

#: Recorder modes: refuse an existing file, replace it, or continue it.
RECORD_MODES = ("new", "overwrite", "append")

# Rows per HDF5 chunk along ``step``.
_CHUNK_ROWS = 4096
# Tries of the final write when a reader holds the file (HDF5 file locking).
_CLOSE_TRIES = 20
_CLOSE_RETRY_S = 0.05


def _lock(path: Path) -> int:
    """Hold an exclusive lock on ``path.lock`` for this recorder (raises :class:`InputError`)."""
    lock_path = path.with_name(path.name + ".lock")
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise InputError("record", "a writable file path", f"{path} ({err.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        if os.fstat(fd).st_ino != os.stat(lock_path).st_ino:
            raise BlockingIOError  # the lock file was removed by its previous holder meanwhile
    except OSError:
        os.close(fd)
        raise InputError(
            "record", "a file no other recorder is writing", f"{path} (locked by {lock_path})"
        ) from None
    return fd


def _unlock(path: Path, fd: int) -> None:
    try:
        os.unlink(path.with_name(path.name + ".lock"))
    except OSError:
        pass
    os.close(fd)


class ExchangeRecorder:
    """Collects :class:`ExchangeRecord` rows and appends them to the file periodically.

    Parameters
    ----------
    path
        NetCDF file to write. Its folder must exist.
    layout
        Field layout of the requests.
    n_turbines
        Number of turbines.
    flush_interval_s
        Seconds between periodic appends [s]; finite.
    attrs
        Extra global attributes (strings or numbers).
    per_turbine
        Whether every row is one turbine's call (ROSCO): adds ``caller_turbine`` and
        ``i_status``.
    mode
        What to do with an existing file: ``"new"`` refuses it, ``"overwrite"`` replaces it,
        ``"append"`` continues it (same layout, farm and ``per_turbine``).
    max_pending
        Most rows kept in memory while writes fail (a full disk, a vanished folder); beyond it
        the oldest are dropped, logged as errors and counted in :attr:`n_dropped` (and the
        file's ``n_dropped`` attribute), so memory stays bounded.

    Raises
    ------
    InputError
        For an unusable path, an existing file in mode ``"new"``, a file another recorder
        holds, an incompatible file to append to, or invalid settings.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        layout: str | FieldLayout,
        n_turbines: int,
        *,
        flush_interval_s: float = 2.0,
        attrs: Mapping[str, Any] | None = None,
        per_turbine: bool = False,
        mode: str = "new",
        max_pending: int = 200_000,
    ):
        self.per_turbine = bool(per_turbine)
        self.path = Path(path)
        if mode not in RECORD_MODES:
            raise InputError("record mode", " or ".join(repr(m) for m in RECORD_MODES), mode)
        if not self.path.parent.is_dir():
            raise InputError("record", "a file in an existing folder", str(self.path))
        if self.path.is_dir():
            raise InputError("record", "a file name, not a folder", str(self.path))
        if mode == "new" and self.path.exists():
            raise InputError(
                "record",
                "a file that does not exist yet (or overwrite / append it: --overwrite, "
                "--append; record_mode=...)",
                str(self.path),
            )
        self.flush_interval_s = check_range(
            "flush_interval_s", flush_interval_s, 0.0, threading.TIMEOUT_MAX, closed="right",
            unit="s",
        )
        self.layout = get_layout(layout)
        self.n_turbines = int(n_turbines)
        self.attrs = dict(attrs or {})
        self.mode = mode
        if isinstance(max_pending, bool) or not isinstance(max_pending, int) or max_pending < 1:
            raise InputError("max_pending", "a positive integer [rows]", max_pending)
        self.max_pending = max_pending
        self.n_dropped = 0
        self._created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        self._rows: list[ExchangeRecord] = []
        self._rows_lock = threading.Lock()
        self._n_written = 0
        self._has_torque = False
        self._write_lock = threading.Lock()
        self._wake = threading.Event()
        self._closing = False
        self._closed = False
        self.n_writes = 0
        self.n_write_errors = 0
        self._lock_fd = _lock(self.path)
        try:
            self._start_file()
        except BaseException:
            _unlock(self.path, self._lock_fd)
            raise
        self._thread = threading.Thread(
            target=self._run, name="robustwf-link-recorder", daemon=True
        )
        self._thread.start()

    def __len__(self) -> int:
        return self._n_written + len(self._rows)

    @property
    def n_pending(self) -> int:
        """Rows appended but not yet written to the file."""
        return len(self._rows)

    def append(self, record: ExchangeRecord) -> None:
        """Add one exchange (cheap: a list append; the write happens in the background).

        Parameters
        ----------
        record
            The exchange.
        """
        if self._closed:
            raise InputError("record", "an open recorder", "closed")
        with self._rows_lock:
            self._rows.append(record)
            if len(self._rows) > self.max_pending:
                self._drop_oldest()

    def _drop_oldest(self) -> None:
        """Drop the oldest half of the pending rows (writes keep failing); caller holds the lock."""
        n = len(self._rows) // 2
        del self._rows[:n]
        self.n_dropped += n
        logger.error(
            "recording to %s keeps failing: dropped the %d oldest unwritten exchanges "
            "(%d so far)",
            self.path,
            n,
            self.n_dropped,
        )

    def flush(self) -> None:
        """Append the pending rows to the file now (still marked ``complete = 0``)."""
        self._write(complete=False, end_reason="")

    def close(self, end_reason: str = "closed") -> None:
        """Stop the background writer, append what is left and mark the file ``complete = 1``.

        Parameters
        ----------
        end_reason
            Why the recording ended, stored in the file.
        """
        if self._closed:
            return
        self._closing = True
        self._wake.set()
        self._thread.join()
        for attempt in range(_CLOSE_TRIES):
            if self._write(complete=True, end_reason=end_reason, quiet=attempt < _CLOSE_TRIES - 1):
                break
            if not self.path.parent.is_dir():
                self._write(complete=True, end_reason=end_reason)
                break
            time.sleep(_CLOSE_RETRY_S)
        self._closed = True
        _unlock(self.path, self._lock_fd)

    def _run(self) -> None:
        while not self._closing:
            self._wake.wait(self.flush_interval_s)
            if self._closing:
                break
            if self._rows:
                self._write(complete=False, end_reason="")

    # ------------------------------------------------------------------ the file
    def _start_file(self) -> None:
        try:
            if self.mode == "append" and self.path.exists():
                self._continue_file()
            else:
                self._create_file()
        except InputError:
            raise
        except (OSError, ValueError) as err:
            raise InputError(
                "record", "a NetCDF file this process can write", f"{self.path} ({err})"
            ) from None

    def _global_attrs(self, n: int, complete: bool, end_reason: str) -> dict[str, Any]:
        lay = self.layout
        attrs: dict[str, Any] = {
            "title": f"robustwf {self.attrs.get('protocol', 'SOWFA')} link exchanges",
            "complete": int(complete),
            "end_reason": end_reason,
            "n_exchanges": int(n),
            "layout": lay.name,
            "layout_inputs": " ".join(lay.inputs),
            "layout_outputs": " ".join(lay.outputs),
            "n_turbines": self.n_turbines,
            "created_utc": self._created,
            "n_dropped": int(self.n_dropped),
        }
        attrs.update({k: v for k, v in self.attrs.items() if k not in attrs})
        return attrs

    def _variables(self) -> list[tuple[str, tuple[str, ...], Any, dict[str, Any]]]:
        """``(name, dims, dtype, attrs)`` of every per-step variable but the torque."""
        lay = self.layout
        kt = ("step", "turbine")
        flags = {"units": "1", "flag_values": np.array([0, 1], dtype=np.int64)}
        out: list[tuple[str, tuple[str, ...], Any, dict[str, Any]]] = [
            (
                "wall_time",
                ("step",),
                np.float64,
                {"units": "s", "long_name": "request arrival, seconds since 1970-01-01 UTC"},
            ),
            ("time", ("step",), np.float64, {"units": "s", "long_name": "simulation time"}),
        ]
        for name in lay.inputs:
            out.append(
                (
                    f"measured_{name}",
                    kt,
                    np.float64,
                    {"units": lay.unit_of(name), "long_name": f"request field {name}"},
                )
            )
        out += [
            (
                "setpoint_yaw_deg",
                kt,
                np.float64,
                {"units": "deg", "long_name": "yaw misalignment setpoint, surrogate (FLORIS) sign"},
            ),
            (
                "setpoint_yaw_compass_deg",
                kt,
                np.float64,
                {"units": "deg", "long_name": "nacelle yaw setpoint sent to SOWFA, compass"},
            ),
            (
                "setpoint_pitch_deg",
                kt,
                np.float64,
                {"units": "deg", "long_name": "blade pitch setpoint"},
            ),
            (
                "setpoint_wind_direction_deg",
                ("step",),
                np.float64,
                {"units": "deg", "long_name": "reference wind direction of the compass conversion"},
            ),
        ]
        out += [(name, ("step",), np.int8, flags) for name in _FLAG_VARS]
        out += [
            (
                "rejected",
                ("step",),
                np.int8,
                {
                    "units": "1",
                    "flag_values": np.array([int(r) for r in RejectReason], dtype=np.int64),
                    "flag_meanings": " ".join(r.name.lower() for r in RejectReason),
                },
            ),
            (
                "latency_s",
                ("step",),
                np.float64,
                {"units": "s", "long_name": "request received to reply ready"},
            ),
            ("request_bytes", ("step",), np.int32, {"units": "bytes"}),
        ]
        if self.per_turbine:
            out += [
                (
                    "caller_turbine",
                    ("step",),
                    np.int32,
                    {"units": "1", "long_name": "index of the calling turbine (-1: unknown)"},
                ),
                (
                    "i_status",
                    ("step",),
                    np.int8,
                    {"units": "1", "long_name": "ROSCO iStatus (0 first, 1 running, -1 last call)"},
                ),
            ]
        return out

    @staticmethod
    def _new_variable(
        f: h5netcdf.File, name: str, dims: tuple[str, ...], dtype: Any, attrs: Mapping[str, Any]
    ) -> None:
        chunks = (_CHUNK_ROWS, f.dimensions["turbine"].size) if len(dims) == 2 else (_CHUNK_ROWS,)
        fill = np.nan if np.dtype(dtype).kind == "f" else None
        var = f.create_variable(name, dims, dtype, chunks=chunks, fillvalue=fill)
        for key, value in attrs.items():
            var.attrs[key] = value

    def _create_file(self) -> None:
        with h5netcdf.File(self.path, "w") as f:
            f.dimensions = {"step": None, "turbine": self.n_turbines}
            f.create_variable("step", ("step",), np.int64, chunks=(_CHUNK_ROWS,))
            f.create_variable("turbine", ("turbine",), np.int64)[:] = np.arange(self.n_turbines)
            for name, dims, dtype, attrs in self._variables():
                self._new_variable(f, name, dims, dtype, attrs)
            if "generator_torque_Nm" in self.layout.outputs:
                self._new_torque(f)
            f.attrs.update(self._global_attrs(0, False, ""))
        self._sync()

    def _continue_file(self) -> None:
        with h5netcdf.File(self.path, "a") as f:
            found = {k: f.attrs.get(k) for k in ("layout_inputs", "n_turbines")}
            want = {"layout_inputs": " ".join(self.layout.inputs), "n_turbines": self.n_turbines}
            names = {name for name, *_ in self._variables()}
            if (
                f.dimensions.get("step") is None
                or not f.dimensions["step"].isunlimited()
                or found != want
                or not names <= set(f.variables)
                or self.per_turbine != ("caller_turbine" in f.variables)
            ):
                raise InputError(
                    "record",
                    f"a recording to append to, written by this recorder for {want}",
                    f"{self.path} ({found})",
                )
            self._n_written = int(f.dimensions["step"].size)
            self._has_torque = "setpoint_generator_torque_Nm" in f.variables
            self._created = str(f.attrs.get("created_utc", self._created))
            f.attrs.update(self._global_attrs(self._n_written, False, ""))
        self._sync()

    def _new_torque(self, f: h5netcdf.File) -> None:
        self._new_variable(
            f,
            "setpoint_generator_torque_Nm",
            ("step", "turbine"),
            np.float64,
            {"units": "N m", "long_name": "generator torque setpoint"},
        )
        self._has_torque = True

    def _sync(self) -> None:
        fd = os.open(self.path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    def _write(self, *, complete: bool, end_reason: str, quiet: bool = False) -> bool:
        with self._write_lock:
            with self._rows_lock:
                rows, self._rows = self._rows, []
            try:
                with h5netcdf.File(self.path, "a") as f:
                    if rows:
                        self._append_rows(f, rows)
                    n = self._n_written + len(rows)
                    f.attrs.update(self._global_attrs(n, complete, end_reason))
                self._sync()
            except Exception:
                with self._rows_lock:
                    self._rows[:0] = rows
                    if len(self._rows) > self.max_pending:
                        self._drop_oldest()
                if not quiet:
                    self.n_write_errors += 1
                    logger.exception(
                        "recording to %s failed; %d rows kept for the next try",
                        self.path,
                        len(self._rows),
                    )
                return False
            self._n_written += len(rows)
            self.n_writes += 1
            return True

    def _append_rows(self, f: h5netcdf.File, rows: list[ExchangeRecord]) -> None:
        lay = self.layout
        n0 = self._n_written
        n1 = n0 + len(rows)
        nan_tm = np.full((self.n_turbines, lay.n_inputs), np.nan)
        nan_t = np.full(self.n_turbines, np.nan)
        values = np.stack([nan_tm if r.values_tm is None else r.values_tm for r in rows])
        yaw = np.stack([r.setpoints.yaw_deg for r in rows])
        wind = np.array([r.setpoints.wind_direction_deg for r in rows])
        torques = [r.setpoints.generator_torque_Nm for r in rows]
        torque = np.stack([nan_t if t is None else t for t in torques])
        columns: dict[str, np.ndarray] = {
            "step": np.arange(n0, n1, dtype=np.int64),
            "wall_time": np.array([r.wall_time_s for r in rows]),
            "time": np.array([r.time_s for r in rows]),
            "setpoint_yaw_deg": yaw,
            "setpoint_yaw_compass_deg": compass_from_yaw(yaw, wind[:, None]),
            "setpoint_pitch_deg": np.stack([r.setpoints.pitch_deg for r in rows]),
            "setpoint_wind_direction_deg": wind,
            "held": np.array([r.held for r in rows], dtype=np.int8),
            "rejected": np.array([r.rejected for r in rows], dtype=np.int8),
            "controller_late": np.array([r.controller_late for r in rows], dtype=np.int8),
            "controller_error": np.array([r.controller_error for r in rows], dtype=np.int8),
            "latency_s": np.array([r.latency_s for r in rows]),
            "request_bytes": np.array([r.request_bytes for r in rows], dtype=np.int32),
        }
        for j, name in enumerate(lay.inputs):
            columns[f"measured_{name}"] = values[:, :, j]
        if self.per_turbine:
            columns["caller_turbine"] = np.array([r.turbine for r in rows], dtype=np.int32)
            columns["i_status"] = np.array([r.status for r in rows], dtype=np.int8)
        if not self._has_torque and np.isfinite(torque).any():
            self._new_torque(f)
        if self._has_torque:
            columns["setpoint_generator_torque_Nm"] = torque
        f.resize_dimension("step", n1)
        for name, column in columns.items():
            f.variables[name][n0:n1] = column


def open_record(path: str | os.PathLike[str]) -> xr.Dataset:
    """Load a recording fully into memory (the file is closed on return).

    Parameters
    ----------
    path
        The recording (NetCDF).
    """
    import xarray as xr  # only where a recording is read: recording itself needs h5netcdf alone

    with xr.open_dataset(path, engine=ENGINE) as dataset:
        return dataset.load()
