# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""``python -m orni_aero.config [DOC]``: write the schema's table (every key,
its default, range, meaning and MAVLink id) into DOC (docs/configuration.md,
from the repository's top, by default) in place of the table there, or print it with ``-``. Run it
after adding or changing a key: test_the_documented_table_is_the_schema
fails until the page holds the schema's table."""

from __future__ import annotations

import sys
from pathlib import Path

from orni_aero.config import schema_markdown
from orni_aero.report import atomic_open

HEADER = "| key | default | allowed | meaning | MAVLink |"


def with_table(page: str, table: str) -> str:
    """``page`` with its table (the lines from HEADER to the first line that
    is no table row) replaced by ``table``."""
    lines = page.splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if line.startswith(HEADER)), None)
    if start is None:
        raise ValueError(f"no table headed {HEADER!r} in the page")
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return "".join(lines[:start]) + table.rstrip("\n") + "\n" + "".join(lines[end:])


def main(argv: list[str]) -> int:
    target = argv[0] if argv else "docs/configuration.md"  # run from the repository
    if target == "-":
        sys.stdout.write(schema_markdown())
        return 0
    try:
        page = Path(target).read_text()
        updated = with_table(page, schema_markdown())
    except (OSError, ValueError) as exc:
        print(f"python -m orni_aero.config: {target}: {exc}", file=sys.stderr)
        return 2
    with atomic_open(target) as f:
        f.write(updated)
    print(f"{target}: the schema's table written")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
