#!/usr/bin/env python3
"""Lengths of the C++ function definitions of the library folders (issue 16).

A function's length is the number of lines from its name to its closing
brace. Comments, string and character literals (raw strings too) and
preprocessor lines are blanked before the braces are matched, so a brace in
a string or comment does not count; lambdas, local classes and blocks inside
a function count toward it. Classes, structs and namespaces are scanned for
the methods they define; brace initializers are skipped.

  function_lengths.py [--root DIR] [--max-lines N] [--allowlist FILE] [--list]

Fails (exit 1) when a function not on the allowlist is over --max-lines, or
a listed one has grown beyond the length the allowlist records for it.
Allowlist lines: `path function lines` (path relative to the root, `#`
starts a comment). Python 3 standard library only.
"""

import argparse
import os
import re
import sys

LIBRARY_FOLDERS = ["core", "io", "events", "sim", "sfm", "ortho", "eval", "pipeline"]
KEYWORDS_BEFORE_PAREN = {"decltype", "alignas", "__attribute__", "noexcept", "sizeof", "alignof",
                         "static_assert", "if", "for", "while", "switch", "return", "throw"}


def blank_literals(text):
    """The text with comments, literals and preprocessor lines as spaces
    (newlines kept, so offsets and line numbers stay those of the file)."""
    out = list(text)
    i, n = 0, len(text)
    line_start = True

    def blank(a, b):
        for k in range(a, b):
            if out[k] != "\n":
                out[k] = " "

    while i < n:
        c = text[i]
        if line_start and c == "#":
            j = i
            while j < n:  # to the end of the line, following continuations
                if text[j] == "\n" and (j == 0 or text[j - 1] != "\\"):
                    break
                j += 1
            blank(i, j)
            i = j
            continue
        if c == "\n":
            line_start = True
            i += 1
            continue
        if c in " \t\r":
            i += 1
            continue
        line_start = False
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            blank(i, j)
            i = j
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            blank(i, j)
            i = j
            continue
        raw = re.match(r'(?:u8|u|U|L)?R"([^()\\\s]{0,16})\(', text[i:i + 24])
        if raw and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            end = text.find(")" + raw.group(1) + '"', i + raw.end())
            end = n if end < 0 else end + len(raw.group(1)) + 2
            blank(i + raw.end() - 1, end - 1)
            i = end
            continue
        if c == '"' or (c == "'" and not (i > 0 and (text[i - 1].isalnum() or text[i - 1] == "_"))):
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            blank(i + 1, min(j, n))
            i = j + 1
            continue
        i += 1
    return "".join(out)


def matching_brace(code, open_pos):
    depth = 0
    for k in range(open_pos, len(code)):
        if code[k] == "{":
            depth += 1
        elif code[k] == "}":
            depth -= 1
            if depth == 0:
                return k
    return len(code) - 1


def strip_template_prefix(header):
    h = header.lstrip()
    while h.startswith("template"):
        k = h.find("<")
        if k < 0:
            break
        depth = 0
        for j in range(k, len(h)):
            if h[j] == "<":
                depth += 1
            elif h[j] == ">":
                depth -= 1
                if depth == 0:
                    h = h[j + 1:].lstrip()
                    break
        else:
            break
    return h


def declarator(header):
    """(name, offset of the name in header) of a function definition's
    header, or None when the header is not one (a class, an initializer)."""
    h = re.sub(r"\b(public|private|protected)\s*:(?!:)", lambda m: " " * len(m.group(0)), header)
    body = strip_template_prefix(h)
    if re.match(r"(class|struct|union|enum|namespace)\b|extern\s*\"", body):
        return None
    op = re.search(r"((?:[A-Za-z_]\w*\s*::\s*)*operator\s*(?:\(\s*\)|[^\s(]+))\s*\(", h)
    if op:
        return re.sub(r"\s+", "", op.group(1)), op.start(1)
    depth = angle = 0
    for k, c in enumerate(h):
        if c == "(":
            if depth == 0 and angle == 0:
                m = re.search(r"((?:[A-Za-z_]\w*\s*::\s*)*~?[A-Za-z_]\w*)\s*$", h[:k])
                if m and m.group(1).split("::")[-1].strip() not in KEYWORDS_BEFORE_PAREN:
                    return re.sub(r"\s+", "", m.group(1)), m.start(1)
                if not m or m.group(1) not in ("decltype", "alignas", "__attribute__"):
                    return None
            depth += 1
        elif c == ")":
            depth -= 1
        elif depth == 0 and c == "<":
            angle += 1
        elif depth == 0 and c == ">" and angle > 0 and h[k - 1] != "-":
            angle -= 1
        elif depth == 0 and angle == 0 and c == "=" and h[k - 1] not in "=!<>" and h[k + 1:k + 2] != "=":
            return None  # a variable with an initializer
    return None


def is_member_brace_init(header, name_offset):
    """True when the header so far is a constructor's and ends in a member
    initialised with braces (`: a_(x), b_` before `{x}`), not the body."""
    k = header.find("(", name_offset)
    if k < 0:
        return False
    depth = 0
    for j in range(k, len(header)):
        if header[j] == "(":
            depth += 1
        elif header[j] == ")":
            depth -= 1
            if depth == 0:
                rest = header[j + 1:]
                return bool(re.search(r"(?<!:):(?!:)", rest) and re.search(r"[\w>]\s*$", rest))
    return False


def container_name(header):
    body = strip_template_prefix(header)
    m = re.match(r"(class|struct|union)\s+(?:\[\[[^\]]*\]\]\s*)?(?:alignas\s*\([^)]*\)\s*)?([A-Za-z_]\w*)", body)
    if m:
        return "class", m.group(2)
    if re.match(r"namespace\b|extern\s*\"", body):
        return "namespace", None
    if re.match(r"enum\b", body):
        return "enum", None
    return None, None


def functions_in_code(code):
    """[(name, first line, last line)] of the function definitions in
    blanked code."""
    found = []
    line_of = []
    line = 1
    for c in code:
        line_of.append(line)
        if c == "\n":
            line += 1

    def scan(pos, end, scope):
        header_start = pos
        depth = 0
        k = pos
        while k < end:
            c = code[k]
            if c == "(":
                depth += 1
            elif c == ")":
                depth -= 1
            elif c in ";}" and depth <= 0:
                header_start = k + 1
                depth = 0
            elif c == "{":
                close = matching_brace(code, k)
                if depth > 0:  # a braced initializer inside an expression
                    k = close + 1
                    continue
                header = code[header_start:k]
                kind, cname = container_name(header)
                if kind in ("class", "namespace"):
                    scan(k + 1, close, scope + [cname] if cname else scope)
                elif kind is None:
                    d = declarator(header)
                    if d and is_member_brace_init(header, d[1]):
                        k = close + 1  # keep the header: the body follows
                        continue
                    if d:
                        name = d[0] if "::" in d[0] or not scope else "::".join(scope + [d[0]])
                        found.append((name, line_of[header_start + d[1]], line_of[close]))
                k = close + 1
                header_start = k
                continue
            k += 1

    scan(0, len(code), [])
    return found


def functions_in_file(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        return functions_in_code(blank_literals(f.read()))


def library_files(root, folders):
    for folder in folders:
        base = os.path.join(root, folder)
        for dirpath, dirnames, filenames in os.walk(base):
            dirnames.sort()
            for name in sorted(filenames):
                if name.endswith((".cc", ".h", ".cpp", ".hpp")):
                    yield os.path.join(dirpath, name)


def read_allowlist(path):
    allowed = {}
    if not path:
        return allowed
    with open(path, encoding="utf-8") as f:
        for number, raw in enumerate(f, 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) != 3 or not parts[2].isdigit():
                raise SystemExit(f"{path}:{number}: expected `path function lines`, got: {raw.strip()}")
            allowed[(parts[0], parts[1])] = int(parts[2])
    return allowed


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    parser.add_argument("--folders", nargs="*", default=LIBRARY_FOLDERS)
    parser.add_argument("--max-lines", type=int, default=150)
    parser.add_argument("--allowlist")
    parser.add_argument("--list", action="store_true", help="print every function with its length")
    args = parser.parse_args(argv)
    root = os.path.abspath(args.root)
    allowed = read_allowlist(args.allowlist)
    failures, seen = [], set()
    for path in library_files(root, args.folders):
        rel = os.path.relpath(path, root)
        for name, first, last in functions_in_file(path):
            length = last - first + 1
            if args.list:
                print(f"{length:5d} {rel}:{first} {name}")
            if length <= args.max_lines:
                continue
            key = (rel, name)
            seen.add(key)
            if key not in allowed:
                failures.append(f"{rel}:{first}: {name} is {length} lines (limit {args.max_lines}); "
                                "split it into named steps")
            elif length > allowed[key]:
                failures.append(f"{rel}:{first}: {name} grew to {length} lines (allowlist: {allowed[key]})")
    for key, length in sorted(allowed.items()):
        if key not in seen:
            print(f"note: {key[0]} {key[1]} ({length}) is no longer over the limit; "
                  "remove it from the allowlist")
    for f in failures:
        print(f)
    if failures:
        return 1
    print(f"function lengths OK: no unlisted function over {args.max_lines} lines")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
