#!/usr/bin/python3
"""Validates translucent manifests against schemas/<kind>.schema.json (JSON Schema 2020-12).

usage: validate_manifests.py [--strict] [--manifests] SCHEMA_DIR PATH...
Each PATH is a manifest or a folder searched recursively for *.json. A JSON object with a
"schema" key ("<kind>/<n>") is validated: manifests (which also have "tool") and description
files (material/1, rig/1); other JSON is skipped unless --strict. Exit 1 on the first
invalid file, with the reason. --manifests skips descriptions (no "tool"): tests leave broken
descriptions behind on purpose, but every manifest a tool writes must be valid.
"""
import json
import pathlib
import sys

import jsonschema


def load_schemas(schema_dir):
    store = {}
    for p in sorted(pathlib.Path(schema_dir).glob("*.schema.json")):
        s = json.loads(p.read_text())
        store[s["$id"]] = s
        store[p.name] = s
    return store


def validate(path, store, strict, manifests_only=False):
    try:
        doc = json.loads(pathlib.Path(path).read_text())
    except (ValueError, UnicodeDecodeError) as e:
        if strict:
            return f"{path}: not JSON ({e})"
        return None
    if not (isinstance(doc, dict) and isinstance(doc.get("schema"), str)):
        return f"{path}: not a translucent manifest or description" if strict else None
    if manifests_only and "tool" not in doc:
        return None
    kind = str(doc["schema"]).split("/")[0]
    schema = store.get(f"{kind}.schema.json")
    if schema is None:
        return f"{path}: no schema for kind '{kind}' in schemas/"
    resolver = jsonschema.RefResolver.from_schema(schema, store=store)
    validator = jsonschema.Draft202012Validator(schema, resolver=resolver)
    errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.path))
    if errors:
        e = errors[0]
        where = "/".join(str(x) for x in e.path)
        what = "manifest" if "tool" in doc else "description"
        return f"{path}: invalid {doc['schema']} {what} at '{where}': {e.message}"
    return None


def main(argv):
    strict = "--strict" in argv
    manifests_only = "--manifests" in argv
    args = [a for a in argv if a not in ("--strict", "--manifests")]
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    store = load_schemas(args[0])
    jsonschema.Draft202012Validator.check_schema(store["manifest.schema.json"])
    for target in args[1:]:
        t = pathlib.Path(target)
        files = sorted(t.rglob("*.json")) if t.is_dir() else [t]
        for f in files:
            if any(part.startswith(".") for part in f.relative_to(t).parts) if t.is_dir() else False:
                continue
            problem = validate(f, store, strict, manifests_only)
            if problem:
                print(problem, file=sys.stderr)
                return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
