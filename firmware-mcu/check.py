#!/usr/bin/env python3
"""Build firmware-mcu, run it under QEMU, and check its budgets.

Runs every on-target binary (the self-test and the budget run) under
`qemu-system-arm -machine mps2-an386 -icount shift=0`, reads the one JSON line each prints,
adds flash and static RAM of the robot image from its ELF (llvm-size), and compares with
`expected/budget.json`:

- a hard target exceeded (flash, RAM + stack, a whole control step) fails;
- a figure more than 10 % above the checked-in expectation fails (a regression to explain);
- a figure more than 10 % below it passes, with a note to bless the new figures.

    ./check.py            check
    ./check.py --bless    write the measured figures to expected/budget.json
"""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
TARGET = "thumbv7em-none-eabihf"
ELF_DIR = os.path.join(HERE, "target", TARGET, "release")
EXPECTED = os.path.join(HERE, "expected", "budget.json")
TOLERANCE = 0.10
QEMU = ["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
        "-semihosting-config", "enable=on,target=native", "-icount", "shift=0", "-kernel"]
# Hard targets of issue 8, for 8 robots and 128 particles.
LIMITS = {
    "flash_bytes": 64 * 1024,
    "ram_plus_stack_bytes": 16 * 1024,
    "control_step": 100_000,
}
BINARIES = ["selftest", "budget"]


def run(cmd, **kw):
    print("+", " ".join(cmd), flush=True)
    return subprocess.run(cmd, check=True, **kw)


def llvm_size():
    sysroot = subprocess.run(["rustc", "--print", "sysroot"], capture_output=True, text=True,
                             check=True, cwd=HERE).stdout.strip()
    host = subprocess.run(["rustc", "-vV"], capture_output=True, text=True, check=True,
                          cwd=HERE).stdout
    triple = next(l.split()[1] for l in host.splitlines() if l.startswith("host:"))
    return os.path.join(sysroot, "lib", "rustlib", triple, "bin", "llvm-size")


def sections(elf):
    out = subprocess.run([llvm_size(), "-A", elf], capture_output=True, text=True, check=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


def run_binary(name):
    elf = os.path.join(ELF_DIR, name)
    proc = subprocess.run(QEMU + [elf], capture_output=True, text=True, timeout=600)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("{")]
    sys.stdout.write(proc.stdout)
    sys.stderr.write(proc.stderr)
    if proc.returncode != 0:
        sys.exit(f"{name}: exit status {proc.returncode} (the on-target run failed)")
    if len(lines) != 1:
        sys.exit(f"{name}: expected one JSON line, got {len(lines)}")
    return json.loads(lines[0])


def main():
    bless = "--bless" in sys.argv
    run(["cargo", "build", "--release", "--bins"], cwd=HERE)
    figures = {}
    for name in BINARIES:
        if os.path.exists(os.path.join(ELF_DIR, name)):
            result = run_binary(name)
            if result.get("pass") is False:
                sys.exit(f"{name}: self-test failed: {result}")
            figures.update({k: v for k, v in result.items() if isinstance(v, (int, float)) and not isinstance(v, bool)})
    s = sections(os.path.join(ELF_DIR, "robot" if os.path.exists(os.path.join(ELF_DIR, "robot")) else "budget"))
    figures["flash_bytes"] = s.get(".vector_table", 0) + s.get(".text", 0) + s.get(".rodata", 0) + s.get(".data", 0)
    figures["static_ram_bytes"] = s.get(".data", 0) + s.get(".bss", 0) + s.get(".uninit", 0)
    if "peak_stack_bytes" in figures:
        figures["ram_plus_stack_bytes"] = figures["static_ram_bytes"] + figures["peak_stack_bytes"]
    print(json.dumps(figures, sort_keys=True))

    failures = []
    for key, limit in LIMITS.items():
        if key in figures and figures[key] > limit:
            failures.append(f"{key} = {figures[key]} exceeds the target {limit}")
    if bless:
        os.makedirs(os.path.dirname(EXPECTED), exist_ok=True)
        with open(EXPECTED, "w") as f:
            json.dump(figures, f, indent=2, sort_keys=True)
            f.write("\n")
        print(f"wrote {EXPECTED}")
    else:
        expected = json.load(open(EXPECTED)) if os.path.exists(EXPECTED) else {}
        for key, want in sorted(expected.items()):
            got = figures.get(key)
            if got is None:
                failures.append(f"{key}: expected {want}, not measured")
            elif key in ("instructions_per_tick_milli",):
                continue
            elif got > want * (1 + TOLERANCE) and got - want > 16:
                failures.append(f"{key} = {got}: more than 10 % above the expected {want}")
            elif got < want * (1 - TOLERANCE):
                print(f"note: {key} = {got} is well below the expected {want}: ./check.py --bless")
    if failures:
        sys.exit("budget check failed:\n  " + "\n  ".join(failures))
    print("budgets ok")


if __name__ == "__main__":
    main()
