"""CPU profile of the whole repair of a realistic blade (issue 6's speed target).

The case: 40 sections, 10 of them defective (a pressure-side defect, l/l0 = 3.5, on sections
16-25), the paper's density, 1 µm noise; read -> ``repair_blade`` -> ``sections.json`` (no loft,
no export). The target is < 0.5 s on the shared 2-core machine.

CPU time (``time.process_time``), not wall time: the machine is shared, so wall time is noisy.
Even CPU time moves by 2x with what runs on the other core: to compare two versions, run them
at the same time (``PYTHONPATH=<other tree>/src python bench/profile_repair.py & python
bench/profile_repair.py``) and compare the ratios. Each stage's time is *exclusive*: the
functions of the repair are wrapped, and a call inside another wrapped call counts for the
innermost one only (so ``fit`` is every fit of a section, intact or a gap filled from the
height prior; ``features`` every feature set, those of sections.json included; ``other`` the
rest: the driver's glue, the uncertainty, the parts and the JSON of sections.json).

Run: ``python bench/profile_repair.py [--repeat N] [--preset NAME] [--sections S] [--profile
{none,cprofile,pyinstrument}] [--top N]``. Not a test; asserts nothing.
"""

from __future__ import annotations

import argparse
import cProfile
import functools
import io
import os
import pstats
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from bladerepair import repair  # noqa: E402
from bladerepair.io.measurement import read_measurements  # noqa: E402
from bladerepair.io.sections import sections_document, write_json  # noqa: E402
from bladerepair.synth import Defect, preset, simulate_to_files  # noqa: E402

#: (module, name, stage): functions whose (exclusive) CPU time makes a stage.
_STAGES = [
    (repair, "order_points", "order"),
    (repair, "_order", "order"),
    (repair, "find_gaps", "order"),
    (repair, "fit_section", "fit"),
    (repair, "_fit_ordered", "fit"),
    (repair, "_fit_ordered_sections", "fit"),
    (repair, "point_features", "features"),
    (repair, "_point_features", "features"),
    (repair, "section_features", "features"),
    (repair, "sections_features", "features"),
    (repair, "register", "register"),
    (repair, "crowded_knots", "deform"),
    (repair, "deform", "deform"),
    (repair, "_band_prior", "prior"),
    (repair, "_prior_fill", "prior"),
    (repair, "point_bounds", "density"),
    (repair, "_count_on_part", "density"),
    (repair, "_gap_intervals", "density"),
]


class StageClock:
    """Exclusive CPU time per stage of wrapped functions."""

    def __init__(self):
        self.total = defaultdict(float)
        self.calls = defaultdict(int)
        self._stack = []  # [stage, start, time of children]
        self._saved = []

    def wrap(self, module, name, stage):
        fn = getattr(module, name)
        clock = self

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            clock._stack.append([stage, time.process_time(), 0.0])
            try:
                return fn(*args, **kwargs)
            finally:
                st, start, inner = clock._stack.pop()
                spent = time.process_time() - start
                clock.total[st] += spent - inner
                clock.calls[st] += 1
                if clock._stack:
                    clock._stack[-1][2] += spent

        self._saved.append((module, name, fn))
        setattr(module, name, wrapper)

    def install(self):
        for module, name, stage in _STAGES:
            if hasattr(module, name):  # the driver's internals change as it is tuned
                self.wrap(module, name, stage)
        # sections_features is also called for the features of sections.json (io.sections)
        import bladerepair.io.sections as sections_io
        self.wrap(sections_io, "sections_features", "features")
        return self

    def uninstall(self):
        for module, name, fn in reversed(self._saved):
            setattr(module, name, fn)
        self._saved.clear()


def make_case(folder: Path, name: str = "compressor", n_sections: int = 40,
              band: tuple[int, int] = (16, 25), side: str = "pressure", seed: int = 0) -> Path:
    blade = preset(name)
    heights = blade.heights(n_sections)
    width = blade.section(float(heights[n_sections // 2])).part_length(side) / 3.5
    defect = Defect(side, center=0.5, width=width, sections=band)
    files = simulate_to_files(folder / "m.csv", blade=blade, n_sections=n_sections, defect=defect,
                              points_per_part="density", noise=0.001, seed=seed)
    return files.measurement_path


def run_once(path: Path, out: Path, clock: StageClock | None = None) -> dict:
    from bladerepair import section as section_module

    section_module._ORDER_CACHE.clear()  # order the sections again, as a fresh run does
    t = {}
    c0 = time.process_time()
    m = read_measurements(path)
    t["read"] = time.process_time() - c0
    c0 = time.process_time()
    result = repair_blade(m)
    t["repair_blade"] = time.process_time() - c0
    c0 = time.process_time()
    write_json(out / "sections.json", sections_document(result))
    t["sections.json"] = time.process_time() - c0
    t["total"] = t["read"] + t["repair_blade"] + t["sections.json"]
    return t


def repair_blade(m):
    return repair.repair_blade(m)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--preset", default="compressor")
    ap.add_argument("--sections", type=int, default=40)
    ap.add_argument("--profile", choices=("none", "cprofile", "pyinstrument"), default="none")
    ap.add_argument("--top", type=int, default=35)
    args = ap.parse_args(argv)
    s = args.sections
    band = (max(2, s // 2 - 4), max(2, s // 2 - 4) + min(9, s - 3))  # 10 defective, intact both sides
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = make_case(tmp, args.preset, s, band)
        run_once(path, tmp)  # warm-up: imports, caches of the first call
        totals = []
        stages = []
        for _ in range(args.repeat):
            clock = StageClock().install()
            try:
                t = run_once(path, tmp, clock)
            finally:
                clock.uninstall()
            totals.append(t)
            st = dict(clock.total)
            st["other"] = t["total"] - sum(st.values()) - t["read"]
            st["read"] = t["read"]
            stages.append((st, dict(clock.calls)))
        print(f"{args.preset}, {s} sections, band {band[0]}-{band[1]} defective; CPU s, "
              f"min of {args.repeat} (median in brackets)")
        for key in totals[0]:
            vals = [x[key] for x in totals]
            print(f"  {key:<14}{min(vals):8.3f}  ({np.median(vals):.3f})")
        print("  stages (exclusive):")
        keys = sorted(stages[0][0], key=lambda k: -stages[0][0][k])
        for key in keys:
            vals = [x[0][key] for x in stages]
            calls = stages[0][1].get(key, "")
            print(f"    {key:<12}{min(vals):8.3f}  ({np.median(vals):.3f})  {calls}")
        if args.profile == "cprofile":
            prof = cProfile.Profile()
            prof.enable()
            run_once(path, tmp)
            prof.disable()
            buf = io.StringIO()
            ps = pstats.Stats(prof, stream=buf).sort_stats("tottime")
            ps.print_stats(args.top)
            buf.write("\n--- by cumulative ---\n")
            ps.sort_stats("cumulative").print_stats(args.top)
            print(buf.getvalue())
        elif args.profile == "pyinstrument":
            from pyinstrument import Profiler
            prof = Profiler(interval=0.0005)
            prof.start()
            run_once(path, tmp)
            prof.stop()
            print(prof.output_text(unicode=False, color=False, show_all=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
