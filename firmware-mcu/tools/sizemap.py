#!/usr/bin/env python3
"""Where the flash of a firmware-mcu ELF goes, by source file and function, inlined code included.

LTO inlines most of the firmware into a few symbols, so `nm --size-sort` says little; this
attributes every instruction's bytes to the source file and function of its innermost inlined
frame (llvm-symbolizer), and to each crate, and lists our functions inlined at many call sites
(the candidates for `#[inline(never)]` when they are cold).

    tools/sizemap.py target/thumbv7em-none-eabihf/release/robot [--top 40]
"""
import argparse
import collections
import re
import subprocess
from pathlib import Path

REPO = str(Path(__file__).resolve().parents[2])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("--top", type=int, default=40)
    args = ap.parse_args()
    dis = subprocess.run(["llvm-objdump", "-d", "--no-show-raw-insn", args.elf],
                         capture_output=True, text=True, check=True).stdout
    addrs = []
    for line in dis.splitlines():
        m = re.match(r"^\s+([0-9a-f]+):\s", line)
        if m:
            addrs.append(int(m.group(1), 16))
    addrs.sort()
    sizes = [b - a for a, b in zip(addrs, addrs[1:])] + [2]
    sym = subprocess.run(["llvm-symbolizer", "--inlining", "--functions=linkage", "--demangle",
                          f"--obj={args.elf}"], input="".join(f"0x{a:x}\n" for a in addrs),
                         capture_output=True, text=True).stdout
    by_file = collections.Counter()
    by_func = collections.Counter()
    by_crate = collections.Counter()
    by_outer = collections.Counter()
    by_owner = collections.Counter()
    # Our functions inlined into others: bytes over all copies, and the call sites they came from.
    inlined = collections.Counter()
    inlined_sites = collections.defaultdict(set)
    for a, n, chunk in zip(addrs, sizes, sym.split("\n\n")):
        rows = chunk.strip().splitlines()
        if len(rows) < 2:
            continue
        func = re.sub(r"::h[0-9a-f]{16}$", "", rows[0])[:240]
        loc = rows[1].rsplit(":", 2)[0]
        f = short(loc)
        by_file[f] += n
        by_func[func] += n
        by_crate[crate(f)] += n
        by_outer[re.sub(r"::h[0-9a-f]{16}$", "", rows[-2])[:240]] += n
        # The innermost frame in our own code (std, heapless, nalgebra inlined into it count there).
        owner = f
        for i in range(1, len(rows), 2):
            g = short(rows[i].rsplit(":", 2)[0])
            if g.startswith(("firmware-core", "firmware-mcu", "protocol/")):
                owner = g
                break
        by_owner[owner] += n
        # rows alternate function and location, innermost first; the last pair is not inlined.
        for i in range(0, len(rows) - 2, 2):
            g = re.sub(r"::h[0-9a-f]{16}$", "", rows[i])
            if g.startswith(("firmware_core::", "firmware_mcu::", "protocol::")):
                inlined[g[:240]] += n
                inlined_sites[g[:240]].add(rows[i + 3])
    total = sum(sizes)
    print(f"code bytes: {total}")
    for title, c in (("crate", by_crate), ("file", by_file), ("our file, std inlined", by_owner), ("function (innermost)", by_func),
                     ("outermost frame", by_outer)):
        print(f"\n== by {title} ==")
        for k, v in c.most_common(args.top):
            print(f"{v:>8} {100 * v / total:5.1f}%  {k}")
    # Where `#[inline(never)]` on cold code pays: a function copied into many call sites.
    print("\n== our functions inlined at 3 or more call sites: bytes, sites, bytes a copy ==")
    rows = sorted(((v, len(inlined_sites[k]), k) for k, v in inlined.items()
                   if len(inlined_sites[k]) >= 3), reverse=True)
    for v, sites, k in rows[:args.top]:
        print(f"{v:>8} {sites:4} {v // sites:6}  {k}")


def short(loc):
    loc = re.sub(r".*/rustc/[0-9a-f]+/library/", "std/", loc)
    loc = re.sub(r".*/registry/src/[^/]+/", "", loc)
    # Our crates, as built in the checkout this script is in.
    if loc.startswith(REPO + "/"):
        loc = loc[len(REPO) + 1:]
    return loc


def crate(path):
    if path.startswith("std/"):
        parts = path.split("/")
        return "/".join(parts[:3]) if parts[1] == "core" else "/".join(parts[:2])
    return path.split("/")[0]


if __name__ == "__main__":
    main()
