"""``python -m robustwf.plant ARGS_FILE``: run one plant against a controller server
(``python -m robustwf.plant --pool``: a plant pool, :mod:`robustwf.plant.pool`).

``ARGS_FILE`` is a pickle of the keywords of :func:`robustwf.plant.driver.run_plant` (written by
:func:`robustwf.closed_loop.run_closed_loop`). The plant runs in a fresh interpreter started with
:mod:`subprocess`, so a closed loop also starts from a daemonic process (a dask worker), where
:mod:`multiprocessing` may not start children.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    """Run the plant described by the pickle file named in ``argv``; returns the exit code.

    Parameters
    ----------
    argv
        ``[ARGS_FILE]`` or ``["--pool"]`` (default ``sys.argv[1:]``).
    """
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--pool"]:
        from robustwf.plant.pool import serve_pool

        return serve_pool()
    from robustwf.plant.driver import run_plant

    if len(argv) != 1:
        sys.stderr.write("usage: python -m robustwf.plant ARGS_FILE | --pool\n")
        return 2
    kwargs = pickle.loads(Path(argv[0]).read_bytes())
    run_plant(**kwargs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
