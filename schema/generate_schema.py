#!/usr/bin/env python3
"""Generates the C++ form of an artifact schema (schema/artifact_v<major>.json).

The reader and writer of epc::io use only what this script emits, so the file layout
cannot drift from the schema: a dataset that is not in the JSON has no identifier to
write it by, and a shape or dtype change in the JSON changes what both sides check.

Output (into --out-dir):
  epc/io/detail/schema_v<major>_ids.hpp   identifiers (enums) and user-block offsets
  schema_v<major>_tables.cpp              epc::io::artifact_schema(): the tables and
                                          the JSON text itself

The script validates the schema first (names, scopes, references, shape expressions,
order of dimension definitions) and exits non-zero with a message on the first error.
--update-readme / --check-readme rewrite or verify the reference tables of
schema/README.md, which are generated from the same file. Standard library only.
"""
import argparse
import json
import os
import re
import sys

SCOPES = ["file", "database", "table"]  # each encloses the next
DTYPES = {"i8": "kInt8", "i32": "kInt32", "i64": "kInt64", "f64": "kFloat64", "string": "kString"}
INTEGER_DTYPES = {"i8", "i32", "i64"}
FIELD_BYTES = {"char[8]": 8, "u32le": 4, "u64le": 8}
IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
NAME = re.compile(r"^[a-z_][a-z0-9_]*$")


class SchemaError(Exception):
    pass


def fail(msg):
    raise SchemaError(msg)


def ident(scope, path):
    """('database', 'problem/Gx') -> 'kDatabase_problem_Gx'; (None, 'nx') -> 'k_nx'.

    Case is kept: the MPC notation distinguishes Gx (a matrix) from gx (its bounds).
    """
    head = scope[:1].upper() + scope[1:] if scope else ""
    return "k" + head + "_" + path.replace("/", "_")


def cstr(s):
    if s is None:
        return "nullptr"
    return json.dumps(s, ensure_ascii=True)


def scope_encloses(outer, inner):
    return SCOPES.index(outer) <= SCOPES.index(inner)


def parse_expr(text, dims, scope, where):
    """'N*nx+nx+N*nu' -> [(1, ['N', 'nx']), (1, ['nx']), (1, ['N', 'nu'])]."""
    if isinstance(text, int):
        if text < 0:
            fail(f"{where}: negative extent {text}")
        return [(text, [])]
    if not isinstance(text, str) or not text:
        fail(f"{where}: expected an integer or an expression string, got {text!r}")
    if not re.fullmatch(r"[A-Za-z0-9_+*]+", text):
        fail(f"{where}: '{text}': only identifiers, integers, '+' and '*' are allowed")
    terms = []
    for term in text.split("+"):
        if not term:
            fail(f"{where}: '{text}': empty term")
        coefficient, names = 1, []
        for factor in term.split("*"):
            if re.fullmatch(r"[0-9]+", factor):
                coefficient *= int(factor)
            elif IDENT.match(factor):
                if factor not in dims:
                    fail(f"{where}: '{text}': unknown dimension '{factor}'")
                if not scope_encloses(dims[factor]["scope"], scope):
                    fail(f"{where}: '{text}': dimension '{factor}' belongs to scope "
                         f"'{dims[factor]['scope']}', not visible from '{scope}'")
                names.append(factor)
            else:
                fail(f"{where}: '{text}': bad factor '{factor}'")
        if len(names) > 4:
            fail(f"{where}: '{text}': at most 4 dimensions per product")
        terms.append((coefficient, names))
    return terms


def load(path):
    with open(path, "r", encoding="utf-8") as f:
        text = f.read()
    try:
        schema = json.loads(text)
    except json.JSONDecodeError as e:
        fail(f"{path}: not valid JSON: {e}")
    return schema, text


def validate(schema):
    m = re.fullmatch(r"([0-9]+)\.([0-9]+)", str(schema.get("version", "")))
    if not m:
        fail("version: expected 'major.minor'")
    major, minor = int(m.group(1)), int(m.group(2))

    ub = schema.get("user_block") or fail("user_block: missing")
    if not isinstance(ub.get("size"), int) or ub["size"] < 512 or ub["size"] & (ub["size"] - 1):
        fail("user_block.size: expected a power of two >= 512 (an HDF5 requirement)")
    magic = ub.get("magic", "")
    if len(magic) != 8 or not magic.isascii():
        fail("user_block.magic: expected 8 ASCII characters")
    offset = 0
    for field in ub.get("fields", []):
        if field.get("offset") != offset:
            fail(f"user_block.fields.{field.get('name')}: expected offset {offset}")
        if field.get("type") not in FIELD_BYTES:
            fail(f"user_block.fields.{field.get('name')}: unknown type {field.get('type')}")
        if not NAME.match(field.get("name", "")):
            fail(f"user_block.fields: bad name {field.get('name')!r}")
        offset += FIELD_BYTES[field["type"]]
    names = [f["name"] for f in ub["fields"]]
    for required in ["magic", "header_version", "user_block_size", "file_length",
                     "payload_digest", "header_digest"]:
        if required not in names:
            fail(f"user_block.fields: '{required}' is required by the loader")
    if offset > ub["size"]:
        fail("user_block.fields: larger than the user block")

    groups = schema.get("groups", [])
    group_paths = {s: {""} for s in SCOPES}
    for g in groups:
        if g.get("scope") not in SCOPES:
            fail(f"groups: bad scope in {g}")
        path = g.get("path", "")
        if not re.fullmatch(r"[a-z_]+(/[a-z_]+)*", path):
            fail(f"groups: bad path {path!r}")
        parent = path.rsplit("/", 1)[0] if "/" in path else ""
        if parent not in group_paths[g["scope"]]:
            fail(f"groups: '{path}' comes before its parent '{parent}'")
        if path in group_paths[g["scope"]]:
            fail(f"groups: duplicate '{path}'")
        group_paths[g["scope"]].add(path)

    datasets = schema.get("datasets", [])
    by_key = {}
    for i, d in enumerate(datasets):
        where = f"datasets[{i}] ({d.get('path')})"
        if d.get("scope") not in SCOPES:
            fail(f"{where}: bad scope")
        if d.get("dtype") not in DTYPES:
            fail(f"{where}: unknown dtype {d.get('dtype')!r}")
        path = d.get("path", "")
        if not re.fullmatch(r"([a-z_]+/)*[A-Za-z_][A-Za-z0-9_]*", path):
            fail(f"{where}: bad path")
        group = path.rsplit("/", 1)[0] if "/" in path else ""
        if group not in group_paths[d["scope"]]:
            fail(f"{where}: group '{group}' is not declared in scope '{d['scope']}'")
        key = (d["scope"], path)
        if key in by_key:
            fail(f"{where}: duplicate")
        by_key[key] = i
        if path.rsplit("/", 1)[-1] in {g["path"].rsplit("/", 1)[-1] for g in groups
                                       if g["scope"] == d["scope"] and
                                       (g["path"].rsplit("/", 1)[0] if "/" in g["path"] else "") == group}:
            fail(f"{where}: name clashes with a group")
        if not isinstance(d.get("shape"), list) or len(d["shape"]) > 3:
            fail(f"{where}: shape: expected a list of at most 3 extents")
        since = d.get("since", f"{major}.0")
        sm = re.fullmatch(r"([0-9]+)\.([0-9]+)", since)
        if not sm or int(sm.group(1)) != major or int(sm.group(2)) > minor:
            fail(f"{where}: since '{since}' is not a version of this major up to {schema['version']}")
        if "unit" in d and (not isinstance(d["unit"], str) or not d["unit"]):
            fail(f"{where}: unit: expected a non-empty string")

    dims = {}
    for i, dm in enumerate(schema.get("dims", [])):
        name = dm.get("name", "")
        where = f"dims[{i}] ({name})"
        if not IDENT.match(name) or name in dims:
            fail(f"{where}: bad or duplicate name")
        if dm.get("scope") not in SCOPES:
            fail(f"{where}: bad scope")
        sources = [k for k in ("value", "sum", "extent", "expr", "count") if k in dm]
        if len(sources) != 1:
            fail(f"{where}: expected exactly one of value, sum, extent, expr, count")
        source = sources[0]
        dm["_source"] = source
        if source in ("value", "sum", "extent"):
            key = (dm["scope"], dm[source])
            if key not in by_key:
                fail(f"{where}: no dataset '{dm[source]}' in scope '{dm['scope']}'")
            d = datasets[by_key[key]]
            dm["_dataset"] = by_key[key]
            if source == "value" and (d["dtype"] not in INTEGER_DTYPES or d["shape"]):
                fail(f"{where}: '{d['path']}' must be an integer scalar")
            if source == "sum" and (d["dtype"] not in INTEGER_DTYPES or len(d["shape"]) != 1):
                fail(f"{where}: '{d['path']}' must be a 1-D integer dataset")
            if source == "extent" and not (0 <= dm.get("axis", -1) < len(d["shape"])):
                fail(f"{where}: axis outside the rank of '{d['path']}'")
        if source == "expr":
            dm["_terms"] = parse_expr(dm["expr"], dims, dm["scope"], where)
        if source == "count" and dm["scope"] != "file":
            fail(f"{where}: counted dimensions are file-scope")
        dims[name] = dm

    for i, d in enumerate(datasets):
        where = f"datasets[{i}] ({d['path']})"
        d["_shape"] = [parse_expr(e, dims, d["scope"], where) for e in d["shape"]]

    attr_keys = set()
    for a in schema.get("attributes", []):
        if a.get("scope") not in ("file", "database"):
            fail(f"attributes: bad scope in {a}")
        if a.get("dtype") != "string":
            fail(f"attributes.{a.get('name')}: only string attributes are supported")
        if len(a.get("shape", [])) > 1:
            fail(f"attributes.{a.get('name')}: rank at most 1")
        key = (a["scope"], a.get("name"))
        if key in attr_keys or not NAME.match(a.get("name", "")):
            fail(f"attributes: bad or duplicate {key}")
        attr_keys.add(key)
    for a in schema.get("dataset_attributes", []):
        if a.get("dtype") != "string" or a.get("shape") != []:
            fail(f"dataset_attributes.{a.get('name')}: only scalar strings are supported")

    idents = {}
    for kind, items in (("dataset", [(d["scope"], d["path"]) for d in datasets]),
                        ("dim", [(None, n) for n in dims]),
                        ("attribute", [(a["scope"], a["name"]) for a in schema["attributes"]]),
                        ("group", [(g["scope"], g["path"]) for g in groups])):
        seen = {}
        for item in items:
            name = ident(*item)
            if name in seen:
                fail(f"{kind} identifiers collide: '{item}' and '{seen[name]}' -> {name}")
            seen[name] = item
        idents[kind] = seen
    return major, minor, dims


def emit_expr(terms, prefix, arrays):
    """Returns a ShapeExpr initializer; appends its term array to `arrays`."""
    name = f"{prefix}"
    parts = []
    for coefficient, names in terms:
        ids = ", ".join(f"static_cast<int>(Dim::{ident(None, n)})" for n in names) or "0"
        parts.append(f"{{{coefficient}, {len(names)}, {{{ids}}}}}")
    arrays.append(f"constexpr ShapeTerm {name}[] = {{{', '.join(parts)}}};")
    return name


def expr_text(terms):
    out = []
    for coefficient, names in terms:
        factors = ([str(coefficient)] if coefficient != 1 or not names else []) + names
        out.append("*".join(factors))
    return "+".join(out)


def generate(schema, text, major, minor, dims):
    datasets = schema["datasets"]
    ub = schema["user_block"]
    ns = f"schema_v{major}"
    scope_enum = {"file": "Scope::kFile", "database": "Scope::kDatabase", "table": "Scope::kTable"}

    h = []
    h.append("// Generated by schema/generate_schema.py from schema/artifact_v%d.json. Do not edit." % major)
    h.append("#pragma once")
    h.append("#include <cstddef>")
    h.append("#include <cstdint>")
    h.append("")
    h.append(f"namespace epc::io::{ns} {{")
    h.append("")
    h.append(f"constexpr int kMajor = {major};")
    h.append(f"constexpr int kMinor = {minor};")
    h.append(f"constexpr const char* kVersion = {cstr(schema['version'])};")
    h.append(f"constexpr const char* kMagic = {cstr(ub['magic'])};")
    h.append(f"constexpr std::size_t kUserBlockSize = {ub['size']};")
    h.append(f"constexpr std::uint32_t kHeaderVersion = {ub['header_version']};")
    h.append("/// Byte offsets of the user-block header fields.")
    end = 0
    for f in ub["fields"]:
        h.append(f"constexpr std::size_t kOffset_{f['name']} = {f['offset']};")
        end = f["offset"] + FIELD_BYTES[f["type"]]
    h.append(f"constexpr std::size_t kHeaderEnd = {end};  ///< reserved (zero) bytes follow")
    h.append("")
    h.append("/// Datasets, in schema order; values index ArtifactSchema::datasets.")
    h.append("enum class Ds : int {")
    for d in datasets:
        h.append(f"  {ident(d['scope'], d['path'])},")
    h.append("  kCount")
    h.append("};")
    h.append("/// Dimensions; values index ArtifactSchema::dims.")
    h.append("enum class Dim : int {")
    for name in dims:
        h.append(f"  {ident(None, name)},")
    h.append("  kCount")
    h.append("};")
    h.append("/// Object attributes; values index ArtifactSchema::attributes.")
    h.append("enum class Attr : int {")
    for a in schema["attributes"]:
        h.append(f"  {ident(a['scope'], a['name'])},")
    h.append("  kCount")
    h.append("};")
    h.append("/// Groups; values index ArtifactSchema::groups.")
    h.append("enum class Group : int {")
    for g in schema["groups"]:
        h.append(f"  {ident(g['scope'], g['path'])},")
    h.append("  kCount")
    h.append("};")
    h.append("")
    h.append(f"}}  // namespace epc::io::{ns}")
    header = "\n".join(h) + "\n"

    c = []
    c.append("// Generated by schema/generate_schema.py from schema/artifact_v%d.json. Do not edit." % major)
    c.append('#include "epc/io/schema.hpp"')
    c.append(f'#include "epc/io/detail/schema_v{major}_ids.hpp"')
    c.append("")
    c.append("namespace epc::io {")
    c.append("namespace {")
    c.append(f"using namespace {ns};")
    c.append("")
    arrays = []
    dim_rows = []
    for name, dm in dims.items():
        src = dm["_source"]
        expr = "{nullptr, nullptr, 0}"
        if src == "expr":
            arr = emit_expr(dm["_terms"], f"kDimTerms_{name}", arrays)
            expr = f"{{{cstr(expr_text(dm['_terms']))}, {arr}, {len(dm['_terms'])}}}"
        source = {"value": "kValue", "sum": "kSum", "extent": "kExtent", "expr": "kExpression",
                  "count": "kCount"}[src]
        dataset = dm.get("_dataset", -1)
        dim_rows.append(
            f"    {{{cstr(name)}, {scope_enum[dm['scope']]}, DimSource::{source}, {dataset}, "
            f"{dm.get('axis', 0)}, {dm.get('offset', 0)}, {expr}, "
            f"{dm.get('min', 0)}, {cstr(dm.get('count'))}, {cstr(dm.get('description', ''))}}},")
    shape_rows = []
    ds_rows = []
    for i, d in enumerate(datasets):
        exprs = []
        for axis, terms in enumerate(d["_shape"]):
            arr = emit_expr(terms, f"kShapeTerms{i}_{axis}", arrays)
            exprs.append(f"{{{cstr(expr_text(terms))}, {arr}, {len(terms)}}}")
        shape = "nullptr"
        if exprs:
            shape = f"kShape{i}"
            shape_rows.append(f"constexpr ShapeExpr {shape}[] = {{{', '.join(exprs)}}};")
        path = d["path"]
        group, name = (path.rsplit("/", 1) if "/" in path else ("", path))
        since = int(d.get("since", "1.0").split(".")[1])
        ds_rows.append(
            f"    {{{cstr(path)}, {cstr(group)}, {cstr(name)}, {scope_enum[d['scope']]}, "
            f"DType::{DTYPES[d['dtype']]}, {len(d['shape'])}, {shape}, {cstr(d.get('unit'))}, "
            f"{'true' if d.get('required', True) else 'false'}, {since}, {cstr(d.get('field'))}, "
            f"{cstr(d.get('description', ''))}}},")
    attr_rows = []
    for a in schema["attributes"]:
        attr_rows.append(
            f"    {{{cstr(a['name'])}, {scope_enum[a['scope']]}, DType::kString, {len(a['shape'])}, "
            f"{'true' if a.get('required', True) else 'false'}, {cstr(a.get('description', ''))}}},")
    dattr_rows = []
    for a in schema["dataset_attributes"]:
        dattr_rows.append(
            f"    {{{cstr(a['name'])}, Scope::kFile, DType::kString, 0, "
            f"{'true' if a.get('required', True) else 'false'}, {cstr(a.get('description', ''))}}},")
    group_rows = []
    for g in schema["groups"]:
        path = g["path"]
        parent, name = (path.rsplit("/", 1) if "/" in path else ("", path))
        group_rows.append(f"    {{{cstr(path)}, {cstr(parent)}, {cstr(name)}, {scope_enum[g['scope']]}, "
                          f"{cstr(g.get('description', ''))}}},")
    c.extend(arrays)
    c.extend(shape_rows)
    c.append("")
    c.append("constexpr GroupSpec kGroups[] = {")
    c.extend(group_rows)
    c.append("};")
    c.append("constexpr AttributeSpec kAttributes[] = {")
    c.extend(attr_rows)
    c.append("};")
    c.append("constexpr AttributeSpec kDatasetAttributes[] = {")
    c.extend(dattr_rows)
    c.append("};")
    c.append("constexpr DimSpec kDims[] = {")
    c.extend(dim_rows)
    c.append("};")
    c.append("constexpr DatasetSpec kDatasets[] = {")
    c.extend(ds_rows)
    c.append("};")
    c.append("")
    c.append("static_assert(sizeof kDatasets / sizeof kDatasets[0] == static_cast<std::size_t>(Ds::kCount));")
    c.append("static_assert(sizeof kDims / sizeof kDims[0] == static_cast<std::size_t>(Dim::kCount));")
    c.append("static_assert(sizeof kAttributes / sizeof kAttributes[0] == static_cast<std::size_t>(Attr::kCount));")
    c.append("static_assert(sizeof kGroups / sizeof kGroups[0] == static_cast<std::size_t>(Group::kCount));")
    c.append("")
    # The JSON text, split so that no single literal approaches compiler limits.
    c.append("constexpr const char* kJson =")
    for line in text.splitlines(keepends=True):
        c.append("    " + json.dumps(line, ensure_ascii=True))
    c.append("    ;")
    c.append("")
    c.append("}  // namespace")
    c.append("")
    c.append("const ArtifactSchema& artifact_schema() {")
    c.append("  static const ArtifactSchema schema{")
    c.append(f"      {cstr(schema.get('format'))}, kMajor, kMinor, kVersion, kMagic, kUserBlockSize, kHeaderVersion,")
    c.append("      {kGroups, sizeof kGroups / sizeof kGroups[0]},")
    c.append("      {kAttributes, sizeof kAttributes / sizeof kAttributes[0]},")
    c.append("      {kDatasetAttributes, sizeof kDatasetAttributes / sizeof kDatasetAttributes[0]},")
    c.append("      {kDims, sizeof kDims / sizeof kDims[0]},")
    c.append("      {kDatasets, sizeof kDatasets / sizeof kDatasets[0]},")
    c.append("      kJson};")
    c.append("  return schema;")
    c.append("}")
    c.append("")
    c.append("}  // namespace epc::io")
    source = "\n".join(c) + "\n"
    return header, source


BEGIN = "<!-- BEGIN GENERATED by schema/generate_schema.py --update-readme; do not edit -->"
END = "<!-- END GENERATED -->"


def shape_text(shape):
    if not shape:
        return "scalar"
    return "[" + ", ".join(str(e) for e in shape) + "]"


def markdown(schema, dims):
    """The reference tables of schema/README.md, from the schema itself."""
    scope_root = {"file": "/", "database": "/databases/{database}/",
                  "table": "/databases/{database}/tables/{table}/"}
    out = []
    out.append("### Attributes of groups\n")
    out.append("| object | attribute | type | description |")
    out.append("| --- | --- | --- | --- |")
    for a in schema["attributes"]:
        obj = "/" if a["scope"] == "file" else "/databases/{database}"
        kind = "string" if not a["shape"] else "string list"
        out.append(f"| `{obj}` | `{a['name']}` | {kind} | {a.get('description', '')} |")
    out.append("\nEvery dataset carries:\n")
    out.append("| attribute | type | description |")
    out.append("| --- | --- | --- |")
    for a in schema["dataset_attributes"]:
        out.append(f"| `{a['name']}` | string | {a.get('description', '')} |")
    out.append("\n### Dimensions\n")
    out.append("| name | defined by | description |")
    out.append("| --- | --- | --- |")
    for name, dm in dims.items():
        src = dm["_source"]
        if src == "value":
            how = f"value of `{dm['value']}`"
        elif src == "sum":
            how = f"sum of `{dm['sum']}`"
        elif src == "extent":
            how = f"extent {dm.get('axis', 0)} of `{dm['extent']}`"
            if dm.get("offset"):
                how += f" {dm['offset']:+d}".replace("+", "+ ").replace("-", "- ")
        elif src == "expr":
            how = f"`{dm['expr']}`"
        else:
            how = f"number of {dm['count']}"
        if dm.get("min"):
            how += f" (>= {dm['min']})"
        out.append(f"| `{name}` | {how} | {dm.get('description', '')} |")
    for scope in ("database", "table"):
        out.append(f"\n### Datasets under `{scope_root[scope]}`\n")
        out.append("| dataset | dtype | shape | unit | holds | description |")
        out.append("| --- | --- | --- | --- | --- | --- |")
        for d in schema["datasets"]:
            if d["scope"] != scope:
                continue
            unit = d.get("unit", "")
            field = d.get("field", "")
            out.append(f"| `{d['path']}` | {d['dtype']} | {shape_text(d['shape'])} | {unit} | "
                       f"`{field}` | {d.get('description', '')} |")
    return "\n".join(out) + "\n"


def readme_with_tables(readme, tables):
    if BEGIN not in readme or END not in readme:
        fail("README: generated-section markers not found")
    head, rest = readme.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + "\n" + tables + END + tail


def write_if_changed(path, content):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if os.path.exists(path):
        with open(path, "r", encoding="utf-8") as f:
            if f.read() == content:
                return
    with open(path, "w", encoding="utf-8") as f:
        f.write(content)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--schema", required=True)
    ap.add_argument("--out-dir", help="where to write the C++ tables")
    ap.add_argument("--update-readme", metavar="README",
                    help="rewrite the generated reference tables of README")
    ap.add_argument("--check-readme", metavar="README",
                    help="exit non-zero if the reference tables of README are out of date")
    args = ap.parse_args()
    try:
        schema, text = load(args.schema)
        major, minor, dims = validate(schema)
        header, source = generate(schema, text, major, minor, dims)
        for path in filter(None, [args.update_readme, args.check_readme]):
            with open(path, "r", encoding="utf-8") as f:
                readme = f.read()
            updated = readme_with_tables(readme, markdown(schema, dims))
            if args.check_readme and updated != readme:
                print(f"{path}: the reference tables differ from {args.schema}; run "
                      f"schema/generate_schema.py --schema {args.schema} --update-readme {path}",
                      file=sys.stderr)
                return 1
            if args.update_readme:
                write_if_changed(path, updated)
    except SchemaError as e:
        print(f"{args.schema}: {e}", file=sys.stderr)
        return 1
    if not args.out_dir:
        return 0
    write_if_changed(os.path.join(args.out_dir, "epc", "io", "detail", f"schema_v{major}_ids.hpp"), header)
    write_if_changed(os.path.join(args.out_dir, f"schema_v{major}_tables.cpp"), source)
    return 0


if __name__ == "__main__":
    sys.exit(main())
