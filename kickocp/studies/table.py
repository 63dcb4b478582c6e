"""The study table: one row per finished point, rewritten atomically as points finish.

``study.csv`` always (after every point: an interrupted study leaves a table of what finished);
``study.parquet`` as well when pyarrow is importable (at the end, and on an interrupt).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from ..result import _atomic_write

CSV, PARQUET, STUDY = "study.csv", "study.parquet", "study.json"
# Columns after the varied keys, in this order; headline figures (toe speed) go after t1.
FIXED = ("status", "cost", "t1")
TRAILING = ("iterations", "solve_time_s", "build_time_s", "task_time_s", "boundary_residual", "max_defect",
            "start", "parent", "worker", "resumed", "message", "config_hash", "folder")


def columns(keys, rows) -> list[str]:
    known = {"index", "start_index", *keys, *FIXED, *TRAILING, "traceback"}
    headline = sorted({c for r in rows for c in r if c not in known})
    starts = ["start_index"] if any("start_index" in r for r in rows) else []
    return ["index", *starts, *keys, *FIXED, *headline, *TRAILING]


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)  # repr: the exact double
    return value


def write_csv(folder: Path, keys, rows: list[dict]) -> Path:
    rows = sorted(rows, key=lambda r: r["index"])
    cols = columns(keys, rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    _atomic_write(folder / CSV, lambda fh: fh.write(buf.getvalue().encode()))
    return folder / CSV


def write_parquet(folder: Path, keys, rows: list[dict]) -> Path | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    rows = sorted(rows, key=lambda r: r["index"])
    cols = columns(keys, rows)
    data = {}
    for c in cols:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif not kinds <= {int, float, bool}:
            values = [None if v is None else str(v) for v in values]
        data[c] = values
    table = pa.table(data)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    payload = sink.getvalue().to_pybytes()
    _atomic_write(folder / PARQUET, lambda fh: fh.write(payload))
    return folder / PARQUET


def read_csv(folder) -> list[dict]:
    """The table's rows, numbers as numbers (floats exactly as written)."""
    with open(Path(folder) / CSV, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: _parse(v) for k, v in r.items()} for r in rows]


def _parse(text: str):
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def write_study(folder: Path, info: dict) -> Path:
    text = json.dumps(info, indent=2, default=repr) + "\n"
    _atomic_write(folder / STUDY, lambda fh: fh.write(text.encode()))
    return folder / STUDY


def read_study(folder) -> dict:
    path = Path(folder) / STUDY
    if not path.is_file():
        raise FileNotFoundError(f"no {STUDY} in {folder}: not a kickocp study folder")
    return json.loads(path.read_text())


#: Ipopt's messages that prove a point has no solution (a classification, not a solver failure).
INFEASIBLE_MESSAGES = ("Infeasible_Problem_Detected",)


def outcome(row: dict) -> str:
    """What became of a point: ``solved``; ``infeasible`` (the solver proved that no trajectory
    meets the constraints); ``failed`` (the solver stopped without a verdict on the point);
    ``error`` (the point did not run to an end: an exception, a lost worker)."""
    status = row.get("status")
    if status in ("solved", "error"):
        return status
    return "infeasible" if str(row.get("message", "")) in INFEASIBLE_MESSAGES else "failed"
