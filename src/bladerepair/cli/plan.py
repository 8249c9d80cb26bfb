"""`bladerepair plan` (placeholder until its issue lands)."""

from __future__ import annotations

from bladerepair.errors import BladeRepairError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("plan", help="(not yet available)", description="Not yet available.")
    p.set_defaults(run=run)


def run(args) -> int:
    raise BladeRepairError("'plan' is not available yet")
