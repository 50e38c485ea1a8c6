"""Recording every exchange of the link to a NetCDF time series that survives a kill.

The recorder keeps rows in memory and a background thread rewrites the whole file every
``flush_interval_s``: it writes ``NAME.part`` in the same folder, ``fsync``s it and renames it
over ``NAME`` with :func:`os.replace`. A reader therefore always finds either the previous or
the new complete file, never a truncated one, and killing the process loses at most the last
flush interval. The attribute ``complete`` is ``0`` in every periodic write and ``1`` only in
the final one written by :meth:`ExchangeRecorder.close`; ``end_reason`` says why it closed.

Layout of the file (engine ``h5netcdf``), dimensions ``step`` (one per request) and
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
import logging
import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from robustwf.conventions import compass_from_yaw
from robustwf.errors import InputError
from robustwf.io import write_netcdf
from robustwf.link.controller import Setpoints
from robustwf.link.protocol import FieldLayout, RejectReason, get_layout

__all__ = ["ExchangeRecord", "ExchangeRecorder", "open_record"]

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


class ExchangeRecorder:
    """Collects :class:`ExchangeRecord` rows and writes them atomically, periodically.

    Parameters
    ----------
    path
        NetCDF file to write. Its folder must exist.
    layout
        Field layout of the requests.
    n_turbines
        Number of turbines.
    flush_interval_s
        Seconds between periodic rewrites [s].
    attrs
        Extra global attributes (strings or numbers).
    per_turbine
        Whether every row is one turbine's call (ROSCO): adds ``caller_turbine`` and
        ``i_status``.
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
    ):
        self.per_turbine = bool(per_turbine)
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise InputError("record", "a file in an existing folder", str(self.path))
        if not (isinstance(flush_interval_s, (int, float)) and flush_interval_s > 0):
            raise InputError("flush_interval_s", "a positive number of seconds", flush_interval_s)
        self.layout = get_layout(layout)
        self.n_turbines = int(n_turbines)
        self.flush_interval_s = float(flush_interval_s)
        self.attrs = dict(attrs or {})
        self._created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        self._rows: list[ExchangeRecord] = []
        self._n_converted = 0
        self._chunks: dict[str, list[np.ndarray]] = {}
        self._write_lock = threading.Lock()
        self._wake = threading.Event()
        self._closing = False
        self._closed = False
        self.n_writes = 0
        self.n_write_errors = 0
        self._write(complete=False, end_reason="")
        self._thread = threading.Thread(
            target=self._run, name="robustwf-link-recorder", daemon=True
        )
        self._thread.start()

    def __len__(self) -> int:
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
        self._rows.append(record)

    def flush(self) -> None:
        """Write the file now (still marked ``complete = 0``)."""
        self._write(complete=False, end_reason="")

    def close(self, end_reason: str = "closed") -> None:
        """Stop the background writer and write the final file with ``complete = 1``.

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
        self._write(complete=True, end_reason=end_reason)
        self._closed = True

    def _run(self) -> None:
        written = 0
        while not self._closing:
            self._wake.wait(self.flush_interval_s)
            if self._closing:
                break
            n = len(self._rows)
            if n != written:
                self._write(complete=False, end_reason="")
                written = n

    def _write(self, *, complete: bool, end_reason: str) -> None:
        with self._write_lock:
            try:
                dataset = self._dataset(complete=complete, end_reason=end_reason)
                write_netcdf(dataset, self.path, make_parents=False)
                self.n_writes += 1
            except Exception:
                self.n_write_errors += 1
                logger.exception("recording to %s failed; the previous file is kept", self.path)

    def _convert_new_rows(self) -> None:
        n = len(self._rows)
        rows = self._rows[self._n_converted : n]
        if not rows:
            return
        lay = self.layout
        nan_tm = np.full((self.n_turbines, lay.n_inputs), np.nan)
        values = np.stack([nan_tm if r.values_tm is None else r.values_tm for r in rows])
        nan_t = np.full(self.n_turbines, np.nan)
        new = {
            "wall_time": np.array([r.wall_time_s for r in rows]),
            "time": np.array([r.time_s for r in rows]),
            "values": values,
            "setpoint_yaw_deg": np.stack([r.setpoints.yaw_deg for r in rows]),
            "setpoint_pitch_deg": np.stack([r.setpoints.pitch_deg for r in rows]),
            "setpoint_generator_torque_Nm": np.stack(
                [
                    nan_t
                    if r.setpoints.generator_torque_Nm is None
                    else r.setpoints.generator_torque_Nm
                    for r in rows
                ]
            ),
            "setpoint_wind_direction_deg": np.array([r.setpoints.wind_direction_deg for r in rows]),
            "held": np.array([r.held for r in rows], dtype=np.int8),
            "rejected": np.array([r.rejected for r in rows], dtype=np.int8),
            "controller_late": np.array([r.controller_late for r in rows], dtype=np.int8),
            "controller_error": np.array([r.controller_error for r in rows], dtype=np.int8),
            "latency_s": np.array([r.latency_s for r in rows]),
            "request_bytes": np.array([r.request_bytes for r in rows], dtype=np.int32),
            "turbine": np.array([r.turbine for r in rows], dtype=np.int32),
            "i_status": np.array([r.status for r in rows], dtype=np.int8),
        }
        for key, arr in new.items():
            self._chunks.setdefault(key, []).append(arr)
        self._n_converted = n

    def _column(self, key: str, shape_tail: tuple[int, ...], dtype: Any) -> np.ndarray:
        chunks = self._chunks.get(key)
        if not chunks:
            return np.zeros((0, *shape_tail), dtype=dtype)
        return np.concatenate(chunks)

    def _dataset(self, *, complete: bool, end_reason: str) -> xr.Dataset:
        self._convert_new_rows()
        lay = self.layout
        n_t = self.n_turbines
        col = self._column
        dims_kt = ("step", "turbine")
        values = col("values", (n_t, lay.n_inputs), float)
        yaw = col("setpoint_yaw_deg", (n_t,), float)
        wind = col("setpoint_wind_direction_deg", (), float)
        torque = col("setpoint_generator_torque_Nm", (n_t,), float)
        data: dict[str, Any] = {
            "wall_time": (
                "step",
                col("wall_time", (), float),
                {"units": "s", "long_name": "request arrival, seconds since 1970-01-01 UTC"},
            ),
            "time": (
                "step",
                col("time", (), float),
                {"units": "s", "long_name": "simulation time"},
            ),
        }
        for j, name in enumerate(lay.inputs):
            data[f"measured_{name}"] = (
                dims_kt,
                values[:, :, j],
                {"units": lay.unit_of(name), "long_name": f"request field {name}"},
            )
        data["setpoint_yaw_deg"] = (
            dims_kt,
            yaw,
            {"units": "deg", "long_name": "yaw misalignment setpoint, surrogate (FLORIS) sign"},
        )
        data["setpoint_yaw_compass_deg"] = (
            dims_kt,
            compass_from_yaw(yaw, wind[:, None]) if yaw.size else yaw,
            {"units": "deg", "long_name": "nacelle yaw setpoint sent to SOWFA, compass"},
        )
        data["setpoint_pitch_deg"] = (
            dims_kt,
            col("setpoint_pitch_deg", (n_t,), float),
            {"units": "deg", "long_name": "blade pitch setpoint"},
        )
        if "generator_torque_Nm" in lay.outputs or np.isfinite(torque).any():
            data["setpoint_generator_torque_Nm"] = (
                dims_kt,
                torque,
                {"units": "N m", "long_name": "generator torque setpoint"},
            )
        data["setpoint_wind_direction_deg"] = (
            "step",
            wind,
            {"units": "deg", "long_name": "reference wind direction of the compass conversion"},
        )
        for name in _FLAG_VARS:
            data[name] = ("step", col(name, (), np.int8), {"units": "1", "flag_values": [0, 1]})
        data["rejected"] = (
            "step",
            col("rejected", (), np.int8),
            {
                "units": "1",
                "flag_values": [int(r) for r in RejectReason],
                "flag_meanings": " ".join(r.name.lower() for r in RejectReason),
            },
        )
        data["latency_s"] = (
            "step",
            col("latency_s", (), float),
            {"units": "s", "long_name": "request received to reply ready"},
        )
        data["request_bytes"] = ("step", col("request_bytes", (), np.int32), {"units": "bytes"})
        if self.per_turbine:
            data["caller_turbine"] = (
                "step",
                col("turbine", (), np.int32),
                {"units": "1", "long_name": "index of the calling turbine (-1: unknown)"},
            )
            data["i_status"] = (
                "step",
                col("i_status", (), np.int8),
                {"units": "1", "long_name": "ROSCO iStatus (0 first, 1 running, -1 last call)"},
            )
        n = data["time"][1].shape[0]
        attrs: dict[str, Any] = {
            "title": f"robustwf {self.attrs.get('protocol', 'SOWFA')} link exchanges",
            "complete": int(complete),
            "end_reason": end_reason,
            "n_exchanges": int(n),
            "layout": lay.name,
            "layout_inputs": " ".join(lay.inputs),
            "layout_outputs": " ".join(lay.outputs),
            "n_turbines": n_t,
            "created_utc": self._created,
        }
        attrs.update({k: v for k, v in self.attrs.items() if k not in attrs})
        return xr.Dataset(
            data,
            coords={"step": np.arange(n, dtype=np.int64), "turbine": np.arange(n_t)},
            attrs=attrs,
        )


def open_record(path: str | os.PathLike[str]) -> xr.Dataset:
    """Load a recording fully into memory (the file is closed on return).

    Parameters
    ----------
    path
        The recording (NetCDF).
    """
    with xr.open_dataset(path, engine=ENGINE) as dataset:
        return dataset.load()
