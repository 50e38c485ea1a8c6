"""Where the CPU of ``robustwf run`` goes, process by process and thread by thread.

Runs ``robustwf run ARGS...`` in this process (``robustwf.cli.main``) while a sampler thread
reads, every 0.25 s, the CPU time of each thread of this process (by thread name) and of each
process below it (the plant pool, its plant, table and figure children); prints the phases of
the main process (imports, before the runs, the runs, the figures) with their wall and CPU
times, the CPU per thread name and per process. Children are sampled, so a child's last 0.25 s
may be missed; the pool's line is its own CPU plus its reaped children's. Needs ``psutil``.

    PYTHONPATH=. python benchmarks/profile_run.py run acc2019 --seed 0 --out /tmp/p --json

Used for the breakdown of the sixth session in ``benchmarks/RESULTS_startup.md``.
"""

from __future__ import annotations

import io
import sys
import threading
import time
from contextlib import redirect_stdout

import psutil

T0, C0 = time.perf_counter(), time.process_time()
MARKS: list[tuple[str, float, float]] = []


def mark(name: str) -> None:
    """Note the wall and CPU time of this process since the start, under ``name``."""
    MARKS.append((name, time.perf_counter() - T0, time.process_time() - C0))


def main(argv: list[str]) -> None:
    """Run ``robustwf`` on ``argv`` under the sampler and print the breakdown."""
    threads: dict[int, tuple[str, float]] = {}
    procs: dict[int, tuple[str, float]] = {}
    done = threading.Event()
    me = psutil.Process()

    def sample() -> None:
        while not done.is_set():
            names = {t.native_id: t.name for t in threading.enumerate()}
            try:
                for th in me.threads():
                    threads[th.id] = (names.get(th.id, "(native)"), th.user_time + th.system_time)
                for child in me.children(recursive=True):
                    with_children = child.ppid() == me.pid
                    cpu = child.cpu_times()
                    total = cpu.user + cpu.system
                    if with_children:
                        total += cpu.children_user + cpu.children_system
                    label = (" ".join(child.cmdline()[-2:]) + " (with its reaped children)"
                             if with_children else "child of the pool")
                    procs[child.pid] = (label, total)
            except psutil.Error:
                pass
            time.sleep(0.25)

    sampler = threading.Thread(target=sample, name="sampler", daemon=True)
    sampler.start()
    import robustwf.cli as cli
    import robustwf.closed_loop as closed_loop
    import robustwf.commands.run as run_command

    mark("imports")
    runs = closed_loop.run_benchmark

    def timed_runs(*args, **kwargs):
        mark("set-up before the runs")
        result = runs(*args, **kwargs)
        mark("the runs")
        return result

    closed_loop.run_benchmark = timed_runs
    if hasattr(run_command, "_FigureWork"):  # figures drawn beside the runs (sixth session)
        finish = run_command._FigureWork.finish

        def timed_finish(self, *args, **kwargs):
            result = finish(self, *args, **kwargs)
            mark("the figures left after the runs")
            return result

        run_command._FigureWork.finish = timed_finish
    else:  # earlier trees: all figures here after the runs
        figures = run_command._figures

        def timed_figures(*args, **kwargs):
            result = figures(*args, **kwargs)
            mark("the figures (after the runs)")
            return result

        run_command._figures = timed_figures
    with redirect_stdout(io.StringIO()):
        cli.main(argv)
    mark("end")
    done.set()
    sampler.join()
    print("main process, cumulative [s]:")
    for name, wall, cpu in MARKS:
        print(f"  {name:34s} wall {wall:7.2f}  CPU {cpu:7.2f}")
    by_name: dict[str, float] = {}
    for name, cpu in threads.values():
        by_name[name] = by_name.get(name, 0.0) + cpu
    print("threads of the main process, CPU [s] (summed over threads of one name):")
    for name, cpu in sorted(by_name.items(), key=lambda x: -x[1]):
        print(f"  {name:34s} {cpu:7.2f}")
    print("processes below it, CPU [s]:")
    for pid, (label, cpu) in procs.items():
        print(f"  {pid:>7} {label:54s} {cpu:7.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
