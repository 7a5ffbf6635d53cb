#!/usr/bin/env python3
"""An exact instruction profile of a firmware-mcu binary under QEMU.

QEMU logs every translated block (`-d in_asm`) and every block it executes (`-d exec,nochain`);
this counts the instructions each address executed, optionally only between calls of
`firmware_mcu::measure::profile_start` and `profile_stop`, and attributes them with
llvm-symbolizer, inlined frames included (LTO inlines most of the firmware into a few functions,
so the inlined frames are what tell where the time goes).

    tools/profile.py target/thumbv7em-none-eabihf/release/budget [--window] [--top 40]

Prints the functions by self instructions (innermost inlined frame) and by inclusive
instructions within inlined code (each frame of the inline stack), and the source lines with the
most instructions. `--asm` adds the disassembly of every executed instruction, each with its count
(gaps marked), to read what a hot line compiled to.
"""
import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile

QEMU = ["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
        "-semihosting-config", "enable=on,target=native", "-icount", "shift=0",
        "-d", "in_asm,exec,nochain"]


def symbol_address(elf, name):
    out = subprocess.run(["llvm-nm", "-C", elf], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split(None, 2)
        if len(parts) == 3 and parts[2].startswith(name):
            return int(parts[0], 16) & ~1
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("--window", action="store_true",
                    help="count only between profile_start and profile_stop")
    ap.add_argument("--top", type=int, default=40)
    ap.add_argument("--asm", action="store_true",
                    help="also print the executed instructions of the disassembly with counts")
    ap.add_argument("--callers", action="append", default=[],
                    help="also list the call sites of functions whose name starts with this")
    args = ap.parse_args()
    start = stop = None
    if args.window:
        start = symbol_address(args.elf, "firmware_mcu::measure::profile_start")
        stop = symbol_address(args.elf, "firmware_mcu::measure::profile_stop")
        if start is None or stop is None:
            sys.exit("profile_start/profile_stop not in the ELF")

    tmp = tempfile.mkdtemp()
    fifo = os.path.join(tmp, "log")
    os.mkfifo(fifo)
    proc = subprocess.Popen(QEMU + ["-D", fifo, "-kernel", args.elf], stdout=subprocess.PIPE,
                            text=True)
    blocks = {}        # guest pc -> instruction addresses of its latest translation
    calls = {}         # address of a bl -> its target
    current = None
    counts = collections.Counter()
    active = not args.window
    insn = re.compile(r"^0x([0-9a-f]{8}):")
    trace = re.compile(r"^Trace \d+: 0x[0-9a-f]+ \[[0-9a-f]+/([0-9a-f]+)/")
    with open(fifo) as log:
        for line in log:
            if line.startswith("Trace"):
                m = trace.match(line)
                if not m:
                    continue
                pc = int(m.group(1), 16)
                if args.window:
                    if pc == start:
                        active = True
                    elif pc == stop:
                        active = False
                if active:
                    for a in blocks.get(pc, (pc,)):
                        counts[a] += 1
            elif line.startswith("IN:"):
                current = []
            elif current is not None:
                m = insn.match(line)
                if m:
                    a = int(m.group(1), 16)
                    b = re.search(r"\sblx?\s+#(0x[0-9a-f]+)", line)
                    if b:
                        calls[a] = int(b.group(1), 16)
                    if not current:
                        blocks[a] = current
                    current.append(a)
                elif not line.strip():
                    current = None
    out = proc.communicate()[0]
    sys.stderr.write(out)
    total = sum(counts.values())
    print(f"instructions counted: {total}")

    addrs = sorted(counts)
    sym = subprocess.run(["llvm-symbolizer", "--inlining", "--functions=linkage", "--demangle",
                          f"--obj={args.elf}"],
                         input="".join(f"0x{a:x}\n" for a in addrs), capture_output=True,
                         text=True).stdout
    frames = sym.split("\n\n")
    self_ = collections.Counter()
    incl = collections.Counter()
    lines = collections.Counter()
    for a, chunk in zip(addrs, frames):
        rows = [r for r in chunk.strip().splitlines()]
        funcs = [clean(rows[i]) for i in range(0, len(rows) - 1, 2)]
        locs = [rows[i] for i in range(1, len(rows), 2)]
        n = counts[a]
        if funcs:
            self_[funcs[0]] += n
            for f in set(funcs):
                incl[f] += n
            lines[short(locs[0])] += n
    print("\n== self (innermost inlined function) ==")
    for f, n in self_.most_common(args.top):
        print(f"{n:>10} {100 * n / total:5.1f}%  {f}")
    print("\n== inclusive within inlined code ==")
    for f, n in incl.most_common(args.top):
        print(f"{n:>10} {100 * n / total:5.1f}%  {f}")
    for name in args.callers:
        target = symbol_address(args.elf, name)
        print(f"\n== call sites of {name} ({target and hex(target)}) ==")
        sites = collections.Counter()
        for a, chunk in zip(addrs, frames):
            if calls.get(a) == target:
                rows = chunk.strip().splitlines()
                where = " <- ".join(f"{clean(rows[i])[:60]} {short(rows[i + 1])}"
                                    for i in range(0, min(len(rows) - 1, 6), 2))
                sites[where] += counts[a]
        for w, n in sites.most_common(args.top):
            print(f"{n:>10}  {w}")
    print("\n== hottest lines ==")
    for f, n in lines.most_common(args.top):
        print(f"{n:>10} {100 * n / total:5.1f}%  {f}")
    if args.asm:
        print("\n== executed instructions ==")
        dis = subprocess.run(["llvm-objdump", "-d", "--no-show-raw-insn", args.elf],
                             capture_output=True, text=True, check=True).stdout
        previous = None
        for line in dis.splitlines():
            m = re.match(r"^\s*([0-9a-f]+):\s*(.*)$", line)
            if not m:
                continue
            a = int(m.group(1), 16)
            if a not in counts:
                continue
            if previous is not None and a - previous > 4:
                print("           ...")
            previous = a
            print(f"{counts[a]:>10}  {a:08x}  {m.group(2)}")


def clean(name):
    name = re.sub(r"::h[0-9a-f]{16}$", "", name)
    return name[:140]


def short(loc):
    loc = re.sub(r".*/(firmware-core|firmware-mcu|protocol|rustc/[0-9a-f]+/library|registry/src/[^/]+)/", r"\1/", loc)
    return loc


if __name__ == "__main__":
    main()
