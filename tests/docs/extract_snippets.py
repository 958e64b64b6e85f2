#!/usr/bin/env python3
"""The C++ snippets of koop's READMEs as programs that compile, so that the docs cannot drift from the code.

Every ```cpp block must follow a line `<!-- snippet: CONTEXT -->`, naming contexts/CONTEXT.cpp: a file with the
declarations the snippet assumes and the lines `// @includes` (where the snippet's leading #include and `using`
lines go) and `// @snippet` (where the rest goes). `<!-- snippet: none -->` marks a block compiled elsewhere
(export_test.sh compiles the koop export example against a real exported header).

  extract_snippets.py OUT_DIR ROOT FILE...    writes OUT_DIR/<file>_<n>.cpp per block; a block without a context
                                              becomes a file that fails to compile, saying so
  extract_snippets.py --print ROOT FILE N     prints the N-th (from 1) ```cpp block of FILE
"""
import os
import re
import sys

MARKER = re.compile(r"^<!--\s*snippet:\s*([A-Za-z0-9_]+)\s*-->\s*$")


def blocks(path):
    """(context or None, first line number, text) for each ```cpp block of `path`."""
    out, context, lines = [], None, open(path, encoding="utf-8").read().split("\n")
    i = 0
    while i < len(lines):
        m = MARKER.match(lines[i])
        if m:
            context = m.group(1)
        elif lines[i].startswith("```cpp"):
            start, body = i + 1, []
            i += 1
            while i < len(lines) and not lines[i].startswith("```"):
                body.append(lines[i])
                i += 1
            out.append((context, start + 1, "\n".join(body) + "\n"))
            context = None
        elif lines[i].strip():
            context = None  # the marker must come right before its block
        i += 1
    return out


def compose(context_text, snippet):
    """The context with the snippet's leading #include/using lines and its body put in place."""
    head, rest = [], snippet.split("\n")
    while rest and (rest[0].startswith("#include") or rest[0].startswith("using namespace") or not rest[0].strip()):
        head.append(rest.pop(0))
    return context_text.replace("// @includes", "\n".join(head)).replace("// @snippet", "\n".join(rest))


def main(argv):
    if argv[1:2] == ["--print"]:
        root, name, n = argv[2], argv[3], int(argv[4])
        sys.stdout.write(blocks(os.path.join(root, name))[n - 1][2])
        return 0
    out_dir, root, files = argv[1], argv[2], argv[3:]
    os.makedirs(out_dir, exist_ok=True)
    for old in os.listdir(out_dir):
        if old.endswith(".cpp"):
            os.remove(os.path.join(out_dir, old))
    contexts = os.path.join(os.path.dirname(os.path.abspath(__file__)), "contexts")
    for name in files:
        slug = name.replace("/", "_").replace(".", "_")
        for n, (context, line, text) in enumerate(blocks(os.path.join(root, name)), 1):
            if context == "none":
                continue
            where = f"{name}:{line}"
            path = os.path.join(contexts, f"{context}.cpp") if context else ""
            if not context or not os.path.isfile(path):
                why = f"has no <!-- snippet: CONTEXT --> line before it" if not context else f"names the missing context {context}"
                program = f'#error "{where}: this C++ snippet {why} (tests/docs/extract_snippets.py)"\n'
            else:
                program = compose(open(path, encoding="utf-8").read(), text)
                program = f"// {where} in the context tests/docs/contexts/{context}.cpp\n" + program
            with open(os.path.join(out_dir, f"{slug}_{n}.cpp"), "w", encoding="utf-8") as f:
                f.write(program)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
