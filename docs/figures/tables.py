#!/usr/bin/env python3
"""Compact text tables of a `telepass sweep` grid (docs/scenarios.md).

usage: python3 docs/figures/tables.py SWEEP_DIR/sweep.csv [INITIAL_ENERGY_J]

One block, the modes side by side: rows the gain axis (highest first),
columns the delays (one character per cell).
  S  stable by the sweep's criterion (the `stable` column)
  U  unstable by it
two_mass_pd grids, with INITIAL_ENERGY_J (the push's kinetic energy):
  ~  unstable by the criterion, but the run ends with less than 1e-6 of the
     initial energy and never saturated: a residual oscillation bounded far
     below the excitation (the growth ratio is 1.000-1.002 there)
wall_contact grids (a contact_force_fidelity column):
  s  stable, but the settled contact force is below 10 % of the human's push
"""
import csv
import sys

path = sys.argv[1]
e0 = float(sys.argv[2]) if len(sys.argv) > 2 else None
rows = list(csv.DictReader(open(path)))
gain_key = list(rows[0].keys())[2]
delays = sorted({float(r["delay_s"]) for r in rows})
gains = sorted({float(r[gain_key]) for r in rows}, reverse=True)
modes = list(dict.fromkeys(r["pc"] for r in rows))


def mark(r):
    if r["stable"] == "true":
        if "contact_force_fidelity" in r and float(r["contact_force_fidelity"]) < 0.1:
            return "s"
        return "S"
    if (
        e0 is not None
        and "energy_final_j" in r
        and float(r["energy_final_j"]) < 1e-6 * e0
        and float(r["saturated_steps"]) == 0
    ):
        return "~"
    return "U"


cell = {(r["pc"], float(r["delay_s"]), float(r[gain_key])): mark(r) for r in rows}
width = max(len(f"{g:g}") for g in gains + [0.0]) + 1
ms = ", ".join(f"{d * 1e3:g}" for d in delays)
print(f"rows: {gain_key}; columns: one-way delay, one character each: {ms} ms")
print(f"{'':>{width}} " + " ".join(f"{m:<{len(delays)}}" for m in modes))
for g in gains:
    line = " ".join("".join(cell.get((m, d, g), "-") for d in delays) for m in modes)
    print(f"{g:>{width}g} {line}")
for m in modes:
    counts = {k: sum(1 for d in delays for g in gains if cell.get((m, d, g)) == k) for k in "SsU~"}
    print(f"{m}: " + ", ".join(f"{k} {v}" for k, v in counts.items() if v))
