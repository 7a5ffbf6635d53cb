#!/usr/bin/env python3
"""Build firmware-mcu, run it under QEMU, and check its budgets.

Runs every on-target binary under `qemu-system-arm -machine mps2-an386 -icount shift=0`:

- `selftest`: four Controllers closing the loop on the chip; must print `"pass": true` and exit 0;
- `robot`: the single-robot image as it would ship, 30 s of its control loop; must pass too
  (it checks that it localized and reached its place) and reports its peak stack;
- `budget`: instructions per call of each hot path and per control step, type sizes.

Each prints one JSON line. To those figures this adds flash and static RAM of the robot image
from its ELF (llvm-size), then checks:

- a hard target of issue 8 exceeded (flash, static RAM + stack, a representative control step)
  fails, unless `expected/budget.json` lists it under "known_misses" (an explicit, reviewed
  waiver with the reason; the figure must then still not regress);
- a budget figure more than 10 % above the checked-in expectation fails (a regression to
  explain); one more than 10 % below passes, with a note to bless the new figures.

    ./check.py            check
    ./check.py --bless    write the measured figures to expected/budget.json (keeps the waivers)
"""
import json
import os
import shutil
import subprocess
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
TARGET = "thumbv7em-none-eabihf"
EXPECTED = os.path.join(HERE, "expected", "budget.json")
TOLERANCE = 0.10
QEMU = ["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
        "-semihosting-config", "enable=on,target=native", "-icount", "shift=0", "-kernel"]
# Hard targets of issue 8, for 8 robots and 128 particles.
LIMITS = {
    "flash_bytes": 64 * 1024,
    # Static RAM and the stack of the control loop (what a control step needs below its caller).
    "ram_plus_stack_bytes": 16 * 1024,
    # The same at boot, while Controller::new builds the firmware's state on the stack.
    "ram_plus_boot_stack_bytes": 16 * 1024,
    "control_step": 100_000,
}
BINARIES = ["selftest", "robot", "budget"]
# Figures compared with the expectation (lower is better): instruction counts and sizes.
BUDGET_PREFIXES = ("filter_", "formation_", "avoidance_", "perception_", "pose_", "control_step",
                   "size_", "fastmath_")
BUDGET_SUFFIXES = ("_bytes",)


def elf_dir():
    """Where cargo puts the release binaries: honours CARGO_TARGET_DIR and build.target-dir."""
    meta = subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps"],
                          capture_output=True, text=True, check=True, cwd=HERE).stdout
    return os.path.join(json.loads(meta)["target_directory"], TARGET, "release")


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
    elf = os.path.join(elf_dir(), name)
    print("+ qemu", name, flush=True)
    proc = subprocess.run(QEMU + [elf], capture_output=True, text=True, timeout=600)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("{")]
    sys.stdout.write(proc.stdout)
    sys.stderr.write(proc.stderr)
    if len(lines) != 1:
        sys.exit(f"{name}: expected one JSON line, got {len(lines)} (exit status {proc.returncode})")
    result = json.loads(lines[0])
    if result.get("pass") is not True:
        sys.exit(f"{name}: FAILED on target: {result}")
    if proc.returncode != 0:
        sys.exit(f"{name}: exit status {proc.returncode} (the on-target run failed)")
    return result


def is_budget(key):
    return key.startswith(BUDGET_PREFIXES) or key.endswith(BUDGET_SUFFIXES)


def toolchain():
    """Makes sure the pinned toolchain has what this needs: the Cortex-M4F target's core library
    and llvm-tools (llvm-size). A fresh machine may have the toolchain but neither, and
    `rustup toolchain install` then only says it is installed: this adds the targets and
    components that rust-toolchain.toml lists, with rustup. Without rustup, says the command."""
    def missing():
        found = subprocess.run(["rustc", "--print", "sysroot"], capture_output=True, text=True,
                               cwd=HERE)
        if found.returncode != 0:
            return ["the pinned toolchain"]
        core = os.path.join(found.stdout.strip(), "lib", "rustlib", TARGET, "lib")
        gaps = [] if os.path.isdir(core) else [f"the {TARGET} target"]
        return gaps + ([] if os.path.exists(llvm_size()) else ["llvm-tools (llvm-size)"])
    gaps = missing()
    if not gaps:
        return
    repo = os.path.dirname(HERE)
    with open(os.path.join(repo, "rust-toolchain.toml"), "rb") as f:
        pinned = tomllib.load(f)["toolchain"]
    commands = [["rustup", "toolchain", "install"],
                ["rustup", "target", "add", *pinned.get("targets", [])],
                ["rustup", "component", "add", *pinned.get("components", [])]]
    said = " && ".join(" ".join(c) for c in commands)
    if shutil.which("rustup") is None:
        sys.exit(f"check.py: the toolchain lacks {' and '.join(gaps)}, and there is no rustup to "
                 f"add them; install rustup, then in {repo} run: {said}")
    print(f"check.py: the toolchain lacks {' and '.join(gaps)}; adding what rust-toolchain.toml "
          "lists", flush=True)
    for command in commands:
        run(command, cwd=repo)
    gaps = missing()
    if gaps:
        sys.exit(f"check.py: still missing {' and '.join(gaps)} after: {said}")


def main():
    bless = "--bless" in sys.argv
    toolchain()
    if shutil.which(QEMU[0]) is None:
        sys.exit(f"check.py: {QEMU[0]} is not installed (Debian: apt-get install qemu-system-arm)")
    run(["cargo", "build", "--release", "--bins"], cwd=HERE)
    figures = {}
    for name in BINARIES:
        result = run_binary(name)
        figures.update({k: v for k, v in result.items()
                        if isinstance(v, (int, float)) and not isinstance(v, bool)})
    s = sections(os.path.join(elf_dir(), "robot"))
    figures["flash_bytes"] = (s.get(".vector_table", 0) + s.get(".text", 0) + s.get(".rodata", 0)
                              + s.get(".data", 0))
    figures["static_ram_bytes"] = s.get(".data", 0) + s.get(".bss", 0) + s.get(".uninit", 0)
    # The robot image's RAM: static, plus the stack a control step takes (measured below the
    # simulation loop's frame, which a real board's loop does not have) and, apart, at boot.
    figures["ram_plus_stack_bytes"] = (figures["static_ram_bytes"]
                                       + figures["robot_step_stack_bytes"])
    figures["ram_plus_boot_stack_bytes"] = (figures["static_ram_bytes"]
                                            + figures["robot_boot_stack_bytes"])
    print(json.dumps(figures, sort_keys=True))

    expected = json.load(open(EXPECTED)) if os.path.exists(EXPECTED) else {}
    waived = expected.get("known_misses", {})
    want_figures = expected.get("figures", {})
    failures = []
    print("\n target                       measured      limit")
    for key, limit in LIMITS.items():
        got = figures.get(key)
        verdict = "ok"
        if got is None:
            failures.append(f"{key}: not measured")
            verdict = "NOT MEASURED"
        elif got > limit:
            verdict = "MISSED (waived: see known_misses)" if key in waived else "MISSED"
            if key not in waived:
                failures.append(f"{key} = {got} exceeds the target {limit}")
        print(f" {key:<27} {got!s:>10} {limit:>10}  {verdict}")
    for key in waived:
        if key in figures and key in LIMITS and figures[key] <= LIMITS[key]:
            print(f"note: {key} now meets its target: remove it from known_misses")
    if bless:
        os.makedirs(os.path.dirname(EXPECTED), exist_ok=True)
        out = {"figures": {k: v for k, v in sorted(figures.items()) if is_budget(k)},
               "known_misses": waived}
        with open(EXPECTED, "w") as f:
            json.dump(out, f, indent=2, sort_keys=True)
            f.write("\n")
        print(f"wrote {EXPECTED}")
    else:
        for key, want in sorted(want_figures.items()):
            got = figures.get(key)
            if got is None:
                failures.append(f"{key}: expected {want}, not measured")
            elif got > want * (1 + TOLERANCE) and got - want > 16:
                failures.append(f"{key} = {got}: more than 10 % above the expected {want}")
            elif got < want * (1 - TOLERANCE):
                print(f"note: {key} = {got} is well below the expected {want}: ./check.py --bless")
    if failures:
        sys.exit("budget check failed:\n  " + "\n  ".join(failures))
    print("budgets ok")


if __name__ == "__main__":
    main()
