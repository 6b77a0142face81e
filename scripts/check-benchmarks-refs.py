#!/usr/bin/python3
"""Every section of docs/BENCHMARKS.md that the code names must exist.

    scripts/check-benchmarks-refs.py [SOURCE_DIR]

Code comments point at figures as `docs/BENCHMARKS.md, "Section name"` (or `...: "Section name": entry`). This reads
every file under src/, bench/, scripts/, tests/ and shaders/, joins comment lines (so that a name may wrap), and
checks that a heading of BENCHMARKS.md contains each quoted name and, where an entry follows the colon, that the
section's text contains the entry. A file that says "check-benchmarks-refs: skip" (its own test) is not read. Prints one line per broken reference and exits 1; 0 when all hold.
"""
import os
import re
import sys

REFERENCE = re.compile(r'BENCHMARKS\.md[,:]?\s*\(?"([A-Za-z][^"$=]*)"(?:\s*:\s*([A-Za-z][\w]*(?: [a-z]+)*))?')
COMMENT = re.compile(r"^\s*(?://+|#+|\*+|/\*+)?\s?")


def sections(page):
    """Heading text -> the section's text (to the next heading of the same or a higher level)."""
    lines = page.split("\n")
    heads = [(i, len(l) - len(l.lstrip("#")), l.lstrip("#").strip()) for i, l in enumerate(lines)
             if l.startswith("#")]
    out = {}
    for n, (i, level, title) in enumerate(heads):
        end = next((j for j, lv, _ in heads[n + 1:] if lv <= level), len(lines))
        out[title] = "\n".join(lines[i:end])
    return out


def references(top):
    for folder in ("src", "bench", "scripts", "tests", "shaders"):
        for root, _, files in os.walk(os.path.join(top, folder)):
            for name in sorted(files):
                path = os.path.join(root, name)
                if path.endswith("check-benchmarks-refs.py") or "/fixtures/" in path:
                    continue
                try:
                    text = open(path, encoding="utf-8").read()
                except (UnicodeDecodeError, OSError):
                    continue
                if "BENCHMARKS" not in text or "check-benchmarks-refs: skip" in text:
                    continue
                joined = " ".join(COMMENT.sub("", line, count=1).strip() for line in text.split("\n"))
                for m in REFERENCE.finditer(joined):
                    yield os.path.relpath(path, top), m.group(1), m.group(2)


def main():
    top = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    page = sections(open(os.path.join(top, "docs", "BENCHMARKS.md"), encoding="utf-8").read())
    broken = 0
    count = 0
    for path, name, entry in references(top):
        count += 1
        found = [text for title, text in page.items() if name in title]
        if not found:
            print('%s: docs/BENCHMARKS.md has no section "%s"' % (path, name))
            broken += 1
        elif entry and not any(entry in text for text in found):
            print('%s: docs/BENCHMARKS.md, "%s" does not mention %s' % (path, name, entry))
            broken += 1
    if count == 0:
        print("no references to docs/BENCHMARKS.md found under %s: wrong folder?" % top)
        return 1
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
