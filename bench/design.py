"""Speed and accuracy of ``drumc design`` on the library's ornaments and on flams
of every width from 10 to 50 ms.

Run as ``.venv/bin/python bench/design.py`` (a few seconds).  Printed per case:
the solve time (quadratures and root finding, plus one engine simulation that
checks the hits) against a 1 s target, and the engine's worst hit error against
the issue's 1 ms and 2 %.
"""

from __future__ import annotations

import time

from drumc.fit.design import DesignSetup, Target, design

CASES = {
    "flam": ([(0.03, 1.2), (0.055, 4.6)], 2),
    "drag": ([(0.03, 1.2), (0.06, 1.2), (0.085, 4.6)], 3),
    "double": ([(0.1, 4.0), (0.18, 4.0)], 1),
    "buzz": ([(0.075, 3.0)] + [(0.075 + 0.02 * k, None) for k in range(1, 8)], 1),
    **{f"flam {ms} ms": ([(0.03, 1.2), (0.03 + ms / 1e3, 4.6)], 2) for ms in (10, 20, 30, 40, 50)},
    # A sustained press: every bounce held at 3 rad/s (free speeds would die away).
    "buzz 40 sustained": ([(0.075 + 0.01 * k, 3.0) for k in range(40)], 1),
}


def main() -> None:
    print(
        f"{'case':<18} {'solve s':>8} (target <= 1)  {'worst ms':>9} (<= 1)  {'worst %':>8} (<= 2)"
    )
    for name, (pairs, main_hit) in CASES.items():
        start = time.perf_counter()
        d = design([Target(t, v) for t, v in pairs], DesignSetup(main_hit=main_hit))
        elapsed = time.perf_counter() - start
        worst_t, worst_v = d.worst
        errors = f"{worst_t * 1e3:9.2e}         {worst_v * 100:8.2e}"
        print(f"{name:<18} {elapsed:8.3f}                {errors}")


if __name__ == "__main__":
    main()
