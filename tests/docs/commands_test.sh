#!/usr/bin/env bash
# Every koop command line the READMEs show — in shell and plain ``` blocks (the usage synopses) and in `koop ...`
# code spans — names a subcommand and flags that `koop SUBCOMMAND --help` lists, so the docs cannot drift from the
# command line.
# Usage: commands_test.sh PATH/TO/koop SOURCE_ROOT DOC...
set -u
koop=$1 root=$2
shift 2
help_dir=$(mktemp -d)
trap 'rm -rf "$help_dir"' EXIT
"$koop" --help >"$help_dir/koop" 2>&1 || { echo "FAIL: koop --help"; exit 1; }
for sub in $(sed -n 's/^  \([a-z-]*\)  .*/\1/p' "$help_dir/koop"); do
  "$koop" "$sub" --help >"$help_dir/$sub" 2>&1
  # Subcommands with subcommands of their own (koop bench SUITE): their help too.
done
python3 - "$root" "$help_dir" "$@" <<'PY'
import os, re, sys
root, help_dir, docs = sys.argv[1], sys.argv[2], sys.argv[3:]
subs = {f for f in os.listdir(help_dir) if f != "koop"}
def commands(text):
    """koop command lines: lines of shell and plain ``` blocks, and `...` code spans, that run koop."""
    out, in_block, commands_block = [], False, False
    for n, line in enumerate(text.split("\n"), 1):
        if line.startswith("```"):
            # Shell blocks and plain ones (the usage synopses) hold commands; C++ and TOML blocks do not.
            in_block = not in_block
            commands_block = in_block and line.strip() in ("```", "```sh", "```bash", "```console")
            continue
        if commands_block:
            out.append((n, line.split(" #")[0]))
        else:
            out.extend((n, span) for span in re.findall(r"`([^`]+)`", line))
    return out
failures = checked = 0
for doc in docs:
    path = os.path.join(root, doc)
    if not os.path.exists(path):
        continue
    for n, line in commands(open(path, encoding="utf-8").read()):
        # "koop SUB ...", "./build/koop SUB ...", "mpirun -np 2 koop SUB ..."; not koop::koop or koop_policy::act.
        m = re.search(r"(?:^|[\s(;&|/])(?:\./)?(?:build/)?koop\s+([a-z][a-z-]*)((?:\s+\S+)*)", line)
        if not m:
            continue
        sub, args = m.group(1), m.group(2)
        where = f"{doc}:{n}: {line.strip()}"
        if sub not in subs:
            print(f"FAIL: {where}: koop has no subcommand '{sub}'")
            failures += 1
            continue
        help_text = open(os.path.join(help_dir, sub), encoding="utf-8").read()
        for word in args.split():
            token = word.lstrip("[(").rstrip("],)|").split("=")[0]
            if not re.fullmatch(r"--?[A-Za-z][\w-]*", token) or token in ("-h", "--help"):
                continue
            if not re.search(r"(?<![\w-])" + re.escape(token) + r"(?![\w-])", help_text):
                print(f"FAIL: {where}: 'koop {sub} --help' does not list {token}")
                failures += 1
        checked += 1
print(f"{checked} koop command lines checked against the --help of each subcommand")
sys.exit(1 if failures or checked == 0 else 0)
PY
