"""Result folders: default names that say what ran and never collide, written whole.

A run's default folder is ``results/<config stem>-<what ran>-<hash>``: the hash is of the run's
identity (the fully resolved config, and what else decides the result: a warm start's or a
replay's source trajectory, the multi-start count), so two runs that differ never share a folder
and a repeated run reuses its own. ``results/<config stem>`` is a symbolic link to the latest run
of the config file as written (no ``--set``, ``--method``, ``--N``, ``--init``, ``--starts`` or
``--controls``), so ``--init results/planar_front_kick`` and ``plot results/planar_front_kick``
read that run and no other.

A folder is replaced whole (:func:`replace_folder`): written as a temporary sibling, then renamed
into place, so an old ``figures/`` or any other leftover never stays beside a newer result.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .spec import RunSpec, as_spec
from .spec import plain as plain_config

RESULTS = Path("results")
HASH_LENGTH = 8  # 32 bits: a collision among a few thousand runs of one config is one in a million
# What a result folder holds; a folder holding anything else is not replaced (it is not ours).
OWN_FILES = ("summary.json", "trajectory.npz")  # kickocp.result.SUMMARY, TRAJECTORY


def current_umask() -> int:
    """The process's umask (files written through mkstemp/mkdtemp get its permissions back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _canonical(value):
    if isinstance(value, RunSpec):
        value = value.to_dict()
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value)  # json writes repr: exact, and 1.0 stays apart from "1.0" and 1
    if isinstance(value, np.integer):
        return int(value)
    return value


def digest(identity) -> str:
    """Short hex digest of a JSON-like identity (dict keys sorted, floats exact)."""
    text = json.dumps(_canonical(identity), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:HASH_LENGTH]


def trajectory_digest(result) -> str:
    """Digest of a result's config and arrays: what a warm start or a replay takes from it (not
    its dense replay, derived from the rest: a result has the digest it had before it was saved
    with one)."""
    arrays = result.primary_arrays
    h = hashlib.sha256(json.dumps(_canonical(result.summary.get("config", {})), sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.asarray(arrays[name])
        h.update(name.encode() + str(a.dtype).encode() + str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes() if a.dtype.kind != "O" else repr(a.tolist()).encode())
    return h.hexdigest()[:HASH_LENGTH]


def run_folder(stem: str, tag: str, identity, root=RESULTS) -> Path:
    """``root/<stem>-<tag>-<digest of identity>``."""
    return Path(root) / f"{stem}-{tag}-{digest(identity)}"


def _is_replaceable(directory: Path) -> bool:
    if not directory.exists():
        return True
    if not directory.is_dir():
        return False
    entries = os.listdir(directory)
    return not entries or any(name in entries for name in OWN_FILES)


def replace_folder(directory, fill) -> Path:
    """Create ``directory`` afresh: ``fill(tmp)`` writes into a temporary sibling, which then
    replaces the old folder whole (a symbolic link in its place is replaced, not followed).

    Refuses (FileExistsError) to replace a folder that is neither empty nor a result folder: a
    mistyped ``--out`` must not delete someone's files.
    """
    directory = Path(directory)
    if not directory.is_symlink() and not _is_replaceable(directory):
        raise FileExistsError(f"{directory} exists and is not a kickocp result folder (no {OWN_FILES[0]}); "
                              "not replacing it")
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=directory.parent, prefix=f".{directory.name}.", suffix=".new"))
    try:
        os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp's 0700 would make results private
        fill(tmp)
        if directory.is_symlink() or directory.is_file():
            directory.unlink()
            os.rename(tmp, directory)
        elif directory.exists():
            old = Path(tempfile.mkdtemp(dir=directory.parent, prefix=f".{directory.name}.", suffix=".old"))
            os.rename(directory, old / "result")  # out of the way: no reader ever sees a mixed folder
            os.rename(tmp, directory)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, directory)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def point(alias, target) -> bool:
    """Make ``alias`` a relative symbolic link to ``target`` (atomically). An alias that is a real
    result folder (an older kickocp wrote there) is replaced; anything else is left alone and
    False returned."""
    alias, target = Path(alias), Path(target)
    if alias.exists() and not alias.is_symlink():
        if not (alias.is_dir() and _is_replaceable(alias)):
            return False
        shutil.rmtree(alias)
    link = Path(tempfile.mktemp(dir=alias.parent, prefix=f".{alias.name}.", suffix=".link"))
    try:
        os.symlink(os.path.relpath(target, alias.parent), link, target_is_directory=True)
        os.replace(link, alias)
    except OSError:
        if link.is_symlink():
            link.unlink()
        return False
    return True


def default_folder(config_path, cfg: RunSpec | dict, tag: str, extras: dict, as_written: RunSpec | dict | None = None,
                   root=RESULTS) -> tuple[Path, Path | None]:
    """The default folder of a run of ``config_path`` resolved to ``cfg`` (``extras``: what else
    decides the result), and the alias ``root/<stem>`` to point at it when the run is the config
    file as written, ``as_written`` (the file's spec as the edge read it, once, before the solve;
    None: no alias). Nothing is read from the file here."""
    stem = Path(config_path).stem
    cfg = plain_config(cfg)
    # How a study would run it ([sweep], kickocp.studies) or a closed loop re-plan it ([replan],
    # kickocp.replan) is no part of what a solve computes.
    computed = {k: v for k, v in cfg.items() if k not in ("sweep", "replan")}
    folder = run_folder(stem, tag, {"config": computed, **extras}, root)
    plain = as_written is not None and not extras and digest(cfg) == digest(as_written)
    return folder, (Path(root) / stem if plain else None)


def solve_tag(spec: RunSpec, init=None, starts=None) -> str:
    """What ran, for a folder name: ``collocation-N60``, ``ms-N120-init``, ``collocation-N60-starts8``."""
    spec = as_spec(spec)
    tag = f"{spec.method.name}-N{spec.method.N}"
    if init is not None:
        tag += "-torus" if init == "torus" else "-init"
    return tag + (f"-starts{starts}" if starts is not None else "")


def simulate_tag(spec: RunSpec, replay: bool) -> str:
    """``gauss6`` or ``gauss6-replay``: the integrator, and whether torques were replayed."""
    return as_spec(spec).simulate.integrator + ("-replay" if replay else "")
