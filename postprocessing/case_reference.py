"""The case-file reference (every section and key with unit, default, allowed values and meaning) as Markdown,
generated from parsph/config.py's SCHEMA, GEOMETRY and GAUGES so that the README cannot drift from the parser.

Usage: python postprocessing/case_reference.py                  # print the Markdown
       python postprocessing/case_reference.py --write README.md  # replace the text between the markers
       python postprocessing/case_reference.py --check README.md  # exit 1 if README.md is out of date
The markers are the lines `<!-- case-reference:start -->` and `<!-- case-reference:end -->`.
Reads the schema of the checkout this script belongs to (its parent directory goes first on sys.path).
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from parsph.config import GAUGES, GEOMETRY, REQUIRED, SCHEMA  # noqa: E402

START = "<!-- case-reference:start -->"
END = "<!-- case-reference:end -->"


def _toml(value):
    """A default as it would be written in the case file."""
    if value is REQUIRED:
        return "**required**"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, float):
        return f"`{value:g}`"
    if isinstance(value, list):
        return "`[" + ", ".join(f"{v:g}" for v in value) + "]`"
    return f"`{value}`"


def _allowed(key):
    kinds = key.kind if isinstance(key.kind, tuple) else (key.kind,)
    names = {float: "number", int: "integer", str: "string", bool: "boolean", list: "list of numbers"}
    text = " or ".join(names.get(k, k.__name__) for k in kinds)
    if key.choices:
        text = "one of " + ", ".join(f'`"{c}"`' for c in key.choices)
    elif key.positive:
        text += ", > 0"
    elif key.non_negative:
        text += ", >= 0"
    if key.ascending:
        text += ", not decreasing"
    return text


def _table(keys):
    rows = ["| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
    for key in keys.values():
        cells = [f"`{key.name}`", key.unit, _toml(key.default), _allowed(key), key.doc]
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return rows


def sections():
    """[(heading, keys)] in case-file order: [case], [geometry] per type, the other sections, then the
    [[gauges]] tables per kind."""
    out = [("[case]", SCHEMA["case"])]
    out += [(f'[geometry] with type = "{kind}"', keys) for kind, keys in GEOMETRY.items()]
    out += [(f"[{name}]", keys) for name, keys in SCHEMA.items() if name != "case"]
    out += [(f'[[gauges]] with kind = "{kind}"', keys) for kind, keys in GAUGES.items()]
    return out


def reference():
    """The generated Markdown (without the markers)."""
    lines = ["<!-- generated from parsph/config.py by postprocessing/case_reference.py; do not edit here, run "
             "`python postprocessing/case_reference.py --write README.md` -->", "",
             "Every key of every section; a key left out takes its default, a **required** key must be given. "
             "Units are SI. `[geometry] type` chooses which geometry keys apply.", ""]
    for heading, keys in sections():
        lines += [f"### {heading}", "", *_table(keys), ""]
    return "\n".join(lines)


def replace_between_markers(text, generated):
    """`text` with everything between the two marker lines replaced by `generated`."""
    if text.count(START) != 1 or text.count(END) != 1 or text.index(START) > text.index(END):
        raise ValueError(f"expected one {START} line followed by one {END} line")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{generated}\n{END}{tail}"


def section_of(text):
    """The text between the markers (as `reference()` would produce it)."""
    head, rest = text.split(START, 1)
    return rest.split(END, 1)[0].strip("\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", metavar="README", help="replace the marked section of this file")
    group.add_argument("--check", metavar="README", help="exit 1 if the marked section is out of date")
    args = parser.parse_args(argv)
    generated = reference()
    if args.write:
        path = Path(args.write)
        path.write_text(replace_between_markers(path.read_text(), generated))
        print(f"{path}: case-file reference updated")
    elif args.check:
        if section_of(Path(args.check).read_text()) != generated.strip("\n"):
            print(f"{args.check}: the case-file reference is out of date; run "
                  f"python postprocessing/case_reference.py --write {args.check}", file=sys.stderr)
            return 1
        print(f"{args.check}: case-file reference up to date")
    else:
        print(generated)
    return 0


if __name__ == "__main__":
    sys.exit(main())
