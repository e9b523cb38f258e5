"""``softbody bench``: the benches, one module a job (docs/benchmark.md).

- :mod:`.core`: the shared cloth benchmark's scene (package data), the row of results and the timing loop;
- :mod:`.cloth`: the cloth bench: softbody's variants, NumPy and a naive Taichi scatter version timed side by
  side, each checked against a reference run, the chart, and ``--contended``;
- :mod:`.limits`: this machine's stream bandwidth and f32 vector peak, measured in the run, and each row's share of them;
- :mod:`.peers`: the same cloth in warp and Newton (``--peers``), where installed;
- :mod:`.rigid`: ``--rigid``, the impulse path on box pyramids, spheres and the snooker break, beside pybullet.

The names below are the ones the command line, the tests and the scripts use.
"""
from .cloth import (bench_softbody, check_physics, main, main_contended, run_bench, run_contended,  # noqa: F401
                    softbody_reference, traffic)
from .core import (BENCH_SCENE, FRAMES, SUBSTEPS, BenchRow, cloth_arrays, load_bench_scene,  # noqa: F401
                   parse_sizes, scene_overrides)
from .limits import Limits, machine_limits, roofline, vector_peak  # noqa: F401
from .peers import have_peer  # noqa: F401
from .rigid import (PYRAMID_DT, RigidBenchRow, bench_rigid_softbody, have_pybullet, main_rigid, tower_scene,  # noqa: F401
                    parse_rows, pyramid_positions, pyramid_scene, run_rigid_bench, spheres_scene)
