"""Studies that scale: declared grids of closed-loop or estimator/optimiser cases, run on
dask.distributed and gathered into one xarray Dataset per study.

The runner (:mod:`robustwf.studies.runner`): :class:`Study`, :func:`run_study`, :func:`gather`.
The named studies (:data:`STUDIES`), each a module with ``make_study(size)``, ``analyse(ds)``,
``figures(ds, analysis, folder)`` and ``summary(ds, analysis)``:

``benchmark``
    The paper's four controllers (greedy, open-loop, closed-loop deterministic, robust) over
    seeds, with the paper's table and figures.
``sigma-sweep``
    Robust sigma against the plant's wind-direction variability, over seeds: gain over greedy
    with confidence intervals.
``estimator-weights``
    The batch estimator's turbine weights (paper 3/2/1, the published code's, uniform, from
    each turbine's wake exposure): estimation error and closed-loop gain.
``estimators``
    Batch least squares against the UKF against the fused wind direction alone: bias, RMSE,
    convergence after a step change, consistency and cost per update.
``calibration``
    Nominal against calibrated wake parameters: slice errors by distance and per-turbine
    power (through :mod:`robustwf.calibration`).
``psi-plant``
    The controller with the paper's Psi against Psi calibrated to the plant's own steady flow
    (the cycle closed on the plant): gains over greedy and the TI estimate against the truth.
``smoke``
    Seconds of steady surrogate evaluations, to check a cluster.

Every study runs from the command line (``robustwf study NAME --size tiny|medium|full``) and
through :func:`run_named`.
"""

from __future__ import annotations

import importlib
import inspect
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from robustwf.errors import InputError
from robustwf.studies.common import SIZES

if TYPE_CHECKING:
    import xarray as xr

    from robustwf.studies.runner import Study, StudyProgress, StudyResult

#: the runner's names, imported from :mod:`robustwf.studies.runner` on first use (it imports
#: xarray, ~0.35 s, which ``robustwf study --help`` and ``--list`` do not need)
_RUNNER_NAMES = frozenset({"CaseOutcome", "Study", "StudyProgress", "StudyResult", "case_key",
                           "execute_case", "gather", "open_study", "run_study"})


def __getattr__(name: str) -> Any:
    """The runner's names (:data:`_RUNNER_NAMES`), imported on first use.

    Parameters
    ----------
    name
        The attribute asked for.
    """
    if name in _RUNNER_NAMES:
        from robustwf.studies import runner

        return getattr(runner, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "SIZES",
    "STUDIES",
    "CaseOutcome",
    "NamedStudyResult",
    "Study",
    "StudyProgress",
    "StudyResult",
    "case_key",
    "execute_case",
    "failed_cases",
    "gather",
    "get_study",
    "open_study",
    "run_named",
    "run_study",
    "study_module",
]

#: study name -> module defining make_study, analyse, figures and summary
STUDIES: dict[str, str] = {
    "benchmark": "robustwf.studies.benchmark",
    "sigma-sweep": "robustwf.studies.sigma_sweep",
    "estimator-weights": "robustwf.studies.weights",
    "estimators": "robustwf.studies.estimators",
    "calibration": "robustwf.studies.calibration",
    "psi-plant": "robustwf.studies.psi_plant",
    "smoke": "robustwf.studies.smoke",
}


def study_module(name: str) -> ModuleType:
    """The module of the named study.

    Parameters
    ----------
    name
        A key of :data:`STUDIES`.
    """
    if name not in STUDIES:
        raise InputError("study", f"one of {sorted(STUDIES)}", name)
    return importlib.import_module(STUDIES[name])


def get_study(name: str, size: str = "tiny", case: str | None = None) -> Study:
    """The named study at ``size`` (``"tiny"``, ``"medium"`` or ``"full"``).

    Parameters
    ----------
    name
        A key of :data:`STUDIES`.
    size
        ``tiny``, ``medium`` or ``full``.
    case
        A case name or file for the studies that take one (``benchmark``); ``None``: the
        study's own.

    Raises
    ------
    InputError
        An unknown size, or a ``case`` for a study that does not take one (field ``case``).
    """
    if size not in SIZES:
        raise InputError("size", f"one of {SIZES}", size)
    make = study_module(name).make_study
    if case is None:
        return make(size)
    if "case" not in inspect.signature(make).parameters:
        takes = sorted(n for n in STUDIES
                       if "case" in inspect.signature(study_module(n).make_study).parameters)
        raise InputError("case", f"no case for study {name!r} (studies that take one: "
                         f"{takes})", case)
    return make(size, case=case)


@dataclass(frozen=True)
class NamedStudyResult:
    """A named study's run: the runner's result, the analysis, the figures and the summary.

    Parameters
    ----------
    result
        :class:`StudyResult` of :func:`run_study`.
    analysis
        Derived quantities (gains, means over seeds with confidence intervals ...).
    figures
        Paths of the PNG figures.
    summary
        Markdown text of the main numbers.
    paths
        Files written: ``dataset``, ``analysis``, ``summary``.
    """

    result: StudyResult
    analysis: xr.Dataset
    figures: list[Path]
    summary: str
    paths: dict[str, Path]


def failed_cases(ds: xr.Dataset, limit: int = 20) -> str:
    """Markdown list of the failed cases of a gathered study and their errors ("" if none).

    Parameters
    ----------
    ds
        The gathered study (its ``error`` variable over the study's dimensions).
    limit
        Most cases listed; the rest are counted.
    """
    import numpy as np

    error = ds["error"]
    dims = error.dims
    lines = []
    for index, message in np.ndenumerate(error.values):
        message = str(message)
        if message in ("", "missing"):
            continue
        where = ", ".join(f"{d}={ds[d].values[i]}" for d, i in zip(dims, index, strict=True))
        parts = message.strip().splitlines() or ["unknown error"]
        text = parts[0] if len(parts) == 1 else f"{parts[0]} ... {parts[-1]}"
        lines.append(f"- `{where}`: {text}")
    if not lines:
        return ""
    more = len(lines) - limit
    shown = lines[:limit] + ([f"- ... and {more} more"] if more > 0 else [])
    return f"\n\n## Failed cases ({len(lines)})\n\n" + "\n".join(shown)


def run_named(name: str, size: str = "tiny", out: str | Path | None = None,
              scheduler: Any = None, progress: bool | Callable[[StudyProgress], None] = True,
              make_figures: bool = True, case: str | None = None, **runner: Any
              ) -> NamedStudyResult:
    """Run a named study, analyse it, draw its figures and write its summary.

    Parameters
    ----------
    name
        A key of :data:`STUDIES`.
    size
        ``"tiny"``, ``"medium"`` or ``"full"``.
    out
        Output folder (default ``studies_out/<name>-<size>``).
    scheduler, progress
        See :func:`run_study`.
    make_figures
        Draw the figures.
    case
        The case of a study that takes one (:func:`get_study`).
    **runner
        Further keywords of :func:`run_study` (``retry_failed``, ``n_workers`` ...).

    Returns
    -------
    NamedStudyResult
        Writes ``<name>.nc`` (the cases), ``<name>_analysis.nc``, ``<name>_summary.md`` and the
        figures into ``out``.
    """
    import xarray as xr

    from robustwf.studies.runner import run_study

    module = study_module(name)
    study = get_study(name, size, case)
    out = Path(out) if out is not None else Path("studies_out") / f"{name}-{size}"
    start = time.perf_counter()
    result = run_study(study, out, scheduler=scheduler, progress=progress, **runner)
    n_finished = int((result.dataset["error"] == "").sum())
    if n_finished:
        analysis = module.analyse(result.dataset)
        figures = list(module.figures(result.dataset, analysis, out)) if make_figures else []
        text = module.summary(result.dataset, analysis)
    else:  # nothing to analyse: no output of the study exists
        analysis, figures = xr.Dataset(), []
        text = f"No case finished ({result.n_failed} of {result.n_cases} failed): no analysis."
    analysis.attrs.update({"study": result.dataset.attrs["study"], "study_name": name,
                           "size": size, "n_finished": n_finished})
    analysis_path = out / f"{study.name}_analysis.nc"
    from robustwf.io import write_netcdf

    write_netcdf(analysis, analysis_path)
    text += failed_cases(result.dataset)
    header = (f"# Study `{name}` ({size})\n\n{study.description}\n\n"
              f"{result.n_cases} cases: {result.n_run} run now, {result.n_cached} stored "
              f"before, {result.n_failed} failed; wall time {time.perf_counter() - start:.0f} "
              f"s.\n\nConfiguration: `{json.dumps(study.settings)}`\n\n")
    summary_path = out / f"{study.name}_summary.md"
    summary_path.write_text(header + text + "\n")
    return NamedStudyResult(result, analysis, figures, text,
                            {"dataset": result.path, "analysis": analysis_path,
                             "summary": summary_path})
