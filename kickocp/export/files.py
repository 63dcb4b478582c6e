"""OpenSim's text formats (Storage .mot/.sto, TRC markers), each file written atomically."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..result import _atomic_write


def _number(value: float) -> str:
    return repr(float(value))  # round-trips exactly: the files carry every digit kickocp has


def write_storage(path: Path, name: str, time, columns: list[str], data) -> Path:
    """An OpenSim Storage file: header, ``endheader``, tab-separated ``time`` and ``columns``.
    Angles are radians (``inDegrees=no``)."""
    data = np.atleast_2d(np.asarray(data, float))
    lines = [name, "version=1", f"nRows={len(time)}", f"nColumns={len(columns) + 1}", "inDegrees=no", "endheader",
             "\t".join(["time", *columns])]
    lines += ["\t".join(_number(v) for v in (t, *row)) for t, row in zip(time, data)]
    _atomic_write(Path(path), lambda fh: fh.write(("\n".join(lines) + "\n").encode()))
    return Path(path)


def write_trc(path: Path, time, markers: dict[str, np.ndarray], units: str = "m") -> Path:
    """Marker paths (each ``(n, 3)``, ground frame) as a TRC file at the grid's mean rate."""
    time = np.asarray(time, float)
    rate = float((len(time) - 1) / (time[-1] - time[0]))
    names = list(markers)
    header = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
              "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
              f"{rate!r}\t{rate!r}\t{len(time)}\t{len(names)}\t{units}\t{rate!r}\t1\t{len(time)}",
              "\t".join(["Frame#", "Time"] + [f"{n}\t\t" for n in names]).rstrip("\t"),
              "\t".join(["", ""] + [f"X{i}\tY{i}\tZ{i}" for i in range(1, len(names) + 1)]),
              ""]
    rows = ["\t".join([str(k + 1), _number(t)] + [_number(v) for n in names for v in markers[n][k]])
            for k, t in enumerate(time)]
    _atomic_write(Path(path), lambda fh: fh.write(("\n".join(header + rows) + "\n").encode()))
    return Path(path)


def read_storage(path) -> tuple[list[str], np.ndarray]:
    """Column labels and the numbers of a Storage file (``time`` first)."""
    lines = Path(path).read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    labels = lines[end + 1].split("\t")
    return labels, np.array([[float(v) for v in line.split("\t")] for line in lines[end + 2 :] if line.strip()])


def atomic_path_write(path: Path, write_to) -> Path:
    """For writers that take a file name (OpenSim's ``printToXML``): written to a scratch
    folder, then moved into place atomically like every other file."""
    path = Path(path)
    with tempfile.TemporaryDirectory() as scratch:
        tmp = Path(scratch) / path.name
        write_to(tmp)
        data = tmp.read_bytes()
    _atomic_write(path, lambda fh: fh.write(data))
    return path
