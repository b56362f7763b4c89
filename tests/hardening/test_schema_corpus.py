"""The JSON Schema (``lenssim schema``) against the malformed-scene corpus: every case that the
loader refuses for a key's own name, type, range, choices or absence, the schema refuses too.

Not covered, by design: non-finite numbers (JSON has no NaN; the schema's bounds cannot see
one), a TOML float where a strict integer is asked (``supersample = 2.0``: JSON Schema's
integer takes 2.0), and everything the loader checks across keys or files (those cases raise a
plain ConfigError)."""

from __future__ import annotations

import copy

import jsonschema
import scene_helpers as h
import test_scene_corpus as corpus

from lenssim import scene as scene_mod
from lenssim.base.errors import (
    ChoiceError,
    ConfigError,
    MissingKeyError,
    RangeError,
    TypeMismatchError,
    UnknownKeyError,
)
from lenssim.scene.tree import scene_json_schema

KEY_CLASSES = (UnknownKeyError, TypeMismatchError, RangeError, ChoiceError, MissingKeyError)


def _beyond_json_schema(err: ConfigError) -> bool:
    return "finite" in err.message or "no decimal point" in err.message


def test_schema_refuses_what_the_loader_refuses_by_key(tmp_path):
    validator = jsonschema.Draft202012Validator(scene_json_schema())
    h.write_support_files(tmp_path)
    checked, accepted = [], []
    for case in corpus.CORPUS:
        doc, _where, args, files = case.values
        if not isinstance(doc, dict) or args or files:  # raw TOML text, --set or extra files
            continue
        try:
            scene_mod.from_dict(copy.deepcopy(doc), source=str(tmp_path / "scene.toml"), base_dir=tmp_path)
            continue  # refused later, at render time
        except ConfigError as err:
            if type(err) not in KEY_CLASSES or _beyond_json_schema(err):
                continue
            checked.append(case.id)
            if validator.is_valid(doc):
                accepted.append(f"{case.id}: {err}")
    assert len(checked) >= 150, len(checked)
    assert not accepted
