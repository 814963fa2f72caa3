"""Tables of result rows (a list of dicts with the same keys) written as CSV."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Sequence


def write_rows(path: str | Path, rows: Sequence[dict[str, Any]], float_format: str = "{:.6g}",
               none: str | None = None) -> None:
    """Write ``rows`` as CSV with a header from the first row's keys.

    Parameters
    ----------
    path : path
        The CSV file (overwritten).
    rows : sequence of dict
        At least one row; every row has the first row's keys.
    float_format : str
        Format of float values (other values are written as they are).
    none : str, optional
        Text for ``None`` values (default: csv's empty field).
    """
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (float_format.format(v) if isinstance(v, float)
                            else (none if v is None and none is not None else v))
                        for k, v in r.items()})
