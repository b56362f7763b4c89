"""``lenssim schema``: print the JSON Schema of scene files (or of sweep files), for editors."""

from __future__ import annotations

import json
import sys


def add_parser(sub) -> None:
    p = sub.add_parser(
        "schema",
        help="print the JSON Schema of scene files (for editors)",
        description="Print the JSON Schema (draft 2020-12) of a scene file: every key with its "
        "type, range, unit, default and one line of documentation, so an editor "
        "can complete and check scene files (e.g. Taplo / Even Better TOML: "
        "#:schema ./scene.schema.json). The loader checks more than the schema "
        "can say (files exist, values that depend on each other).",
    )
    p.add_argument("--sweep", action="store_true", help="the schema of sweep files (lenssim batch) instead")
    p.add_argument(
        "--markdown",
        action="store_true",
        help="print the scene file's key tables as Markdown instead (as in scenes/README.md)",
    )
    p.add_argument("--indent", type=int, default=2, metavar="N", help="indentation of the JSON (default 2)")
    p.set_defaults(func=run)


def run(args) -> int:
    from lenssim.base.errors import UserError

    if not 0 <= args.indent <= 16:
        raise UserError(f"--indent: must be within 0..16 (got {args.indent})")
    if args.markdown:
        if args.sweep:
            raise UserError("--markdown: the key tables are the scene file's (sweep files: sweeps/README.md)")
        from lenssim.scene.tree import markdown

        sys.stdout.write(markdown())
        return 0
    if args.sweep:
        from lenssim.batch.sweep import sweep_json_schema

        schema = sweep_json_schema()
    else:
        from lenssim.scene.tree import scene_json_schema

        schema = scene_json_schema()
    sys.stdout.write(json.dumps(schema, indent=args.indent or None, ensure_ascii=False) + "\n")
    return 0
