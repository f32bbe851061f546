"""Generate ``docs/scenarios.md`` from the scenario schema: ``python -m formflight.scenarios.docs [PATH]``."""

from __future__ import annotations

import sys
from pathlib import Path

from .files import FORMATION, SCHEMA
from .schema import document

HEADER = """# Scenario file reference

Scenario files are TOML. The shipped ones (`formflight list`) live in
`src/formflight/scenarios/`; any other file is given by path. Every key is checked:
an unknown key, a wrong type or an out-of-range value stops with an error that names
the key, the value and what is allowed (with the closest key for a typo), exit status 2.

Overrides from the command line: `--dt`, `--t-final`, and `--set key=value` for any
key (values are parsed as TOML, bare words kept as text: `--set sim.integrator=euler`;
a vehicle is addressed by name or index: `--set vehicle.leader.controller.kind=stsm`).

A window `[t0, t1]` that ends after `t_final` (a shortened run) is clipped to
`t_final`, or replaced by the run's second half when it starts after it.

A disturbance is either one signal for all six channels (`kind = ...` and its keys)
or one per channel (`x = {kind = ...}`, `phi = {...}`; unnamed channels get none).

This table is generated from `formflight.scenarios.files.SCHEMA` (`python -m formflight.scenarios.docs`).

| key | type | default | allowed; unit | meaning |
|---|---|---|---|---|
"""


FORMATION_HEADER = """
## `[formation]`: many vehicles from a shape

A file with one `[[vehicle]]` and a `[formation]` table flies that vehicle as the leader of `count`
vehicles placed in a shape on its axes (x forward, y left, z up), each follower following a vehicle
nearer the leader (`formflight.model.shapes`). Before the keys above are checked the table is
expanded into the followers' `[[vehicle]]` tables, named `f1`, `f2`, ..., started in their places,
each with the keys of `formation.follower` and its `follower` place; `formflight show` prints them.

| key | type | default | allowed; unit | meaning |
|---|---|---|---|---|
"""


def render() -> str:
    return (HEADER + "\n".join(document(SCHEMA)) + "\n" + FORMATION_HEADER
            + "\n".join(document(FORMATION, "formation")) + "\n")


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else Path("docs/scenarios.md")
    path.write_text(render())


if __name__ == "__main__":
    main()
