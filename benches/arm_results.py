"""The arm section of docs/results.md: the built-in ur5-track, panda-track, panda-payload and fr3-track with all
four controllers, Table 3 style (MA and RMS error per joint in degrees over 5 ≤ t ≤ 8 s), and
their figures (per controller: tracking, error, torque, gains; per scenario: the errors of all four).

Run: python benches/arm_results.py [--out DIR]   (prints Markdown tables; figures go to DIR)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

import tlsmc
from tlsmc.plotting import plot_errors

SCENARIOS = ("ur5-track", "panda-track", "panda-payload", "fr3-track")
WINDOW = (5.0, 8.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="tlsmc-out/arms", help="folder for the figures")
    args = ap.parse_args()
    matplotlib.use("Agg")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in SCENARIOS:
        sc = tlsmc.builtin(name)
        results = sc.run_all()
        n = sc.joints
        head = " | ".join(f"J{j + 1}" for j in range(n))
        print(f"\n### {name}: MA (RMS) in degrees over {WINDOW[0]:g}–{WINDOW[1]:g} s\n")
        print(f"| controller | {head} | max |τ| / τ_max |")
        print("|---" * (n + 2) + "|")
        for c, r in results.items():
            m = r.metrics(WINDOW)
            cells = " | ".join(f"{m.ma_deg[j]:.3f} ({m.rms_deg[j]:.3f})" for j in range(n))
            sat = float((abs(r.tau) / sc.raw.tau_max).max())
            print(f"| {c} | {cells} | {sat:.2f} |")
            r.plot(title=f"{name}: {c}").savefig(out / f"{name}_{c}.png", dpi=90)
        plot_errors(results, steady=WINDOW, title=f"{name}: control errors").savefig(out / f"{name}_errors.png", dpi=90)
    print(f"\nfigures in {out}/")


if __name__ == "__main__":
    main()
