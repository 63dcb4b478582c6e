"""Checks of summary.json against kickocp/result.schema.json by jsonschema (an implementation of
JSON Schema independent of kickocp: the dev extra installs it)."""

from __future__ import annotations

import contextlib
import json
from functools import lru_cache
from pathlib import Path

import jsonschema

from kickocp import result as result_module


@lru_cache(maxsize=1)
def validator() -> jsonschema.protocols.Validator:
    schema = json.loads(result_module.SCHEMA_FILE.read_text())
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def errors(summary: dict) -> list[str]:
    return [f"{'/'.join(map(str, e.absolute_path)) or '(top)'}: {e.message}" for e in validator().iter_errors(summary)]


def check_folder(folder) -> None:
    summary = json.loads((Path(folder) / result_module.SUMMARY).read_text())
    problems = errors(summary)
    assert not problems, f"{folder}/summary.json does not follow result.schema.json:\n" + "\n".join(problems[:20])


WRITTEN: list[Path] = []  # every folder saved in this test process


@contextlib.contextmanager
def validating_saves():
    original = result_module.Result.save

    def save(self, directory, *args, **kwargs):  # (extra_files: a study point's start.npz)
        folder = original(self, directory, *args, **kwargs)
        check_folder(folder)
        WRITTEN.append(Path(folder))
        return folder

    result_module.Result.save = save
    try:
        yield
    finally:
        result_module.Result.save = original
