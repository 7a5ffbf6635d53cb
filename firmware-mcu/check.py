#!/usr/bin/env python3
"""Build firmware-mcu for each chip, run it under QEMU, and check its budgets.

Two images of the same firmware, each run with `-icount shift=0` (instruction counts exact and
repeatable):

- **mps2-an386** (`qemu-system-arm -machine mps2-an386`): a Cortex-M4F FPGA image; report and
  exit status by semihosting;
- **stm32f405** (`-machine netduinoplus2`, cargo feature `stm32f405`): the Crazyflie 2.x's MCU
  with its real memory map, clocks from stm32f4xx-hal and the report on USART2 (no semihosting:
  this script ends the run once it has read the report).

On each, every binary prints one JSON line:

- `selftest`: four Controllers closing the loop on the chip; must print `"pass": true`;
- `robot`: the single-robot image as it would ship, 30 s of its control loop; must pass too
  (it checks that it localized and reached its place) and reports its peak stack;
- `budget`: instructions per call of each hot path and per control step, type sizes.

To those figures this adds flash and static RAM of the robot image from its ELF (llvm-size).
On the mps2-an386 it also builds the laser-less robot image (`--no-default-features`: firmware-core
without `laser` and `corridor`), runs it (it must pass the robot's own checks) and adds its flash,
static RAM and stacks as `*_min` figures. Then it checks, image by image:

- a hard target (`LIMITS`: flash, static RAM + stack, a representative control step, the worst
  step's budget) exceeded fails, unless `expected/budget.json` lists it under "known_misses"
  (an explicit, reviewed waiver with the reason; the figure must then still not regress);
- a budget figure more than 10 % above the checked-in expectation fails (a regression to
  explain); one more than 10 % below passes, with a note to bless the new figures;
- the budget tables in README.md are the ones `expected/budget.json` renders (so that the
  README cannot drift from the checked-in figures).

    ./check.py            check
    ./check.py --bless    write the measured figures to expected/budget.json (keeps the
                          waivers) and the README's tables from them
    ./check.py --readme   only rewrite the README's tables from expected/budget.json
"""
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
TARGET = "thumbv7em-none-eabihf"
EXPECTED = os.path.join(HERE, "expected", "budget.json")
README = os.path.join(HERE, "README.md")
TOLERANCE = 0.10
QEMU_TIMEOUT_S = 600
BINARIES = ["selftest", "robot", "budget"]

# The Controller's worst-case budget per step: its worst constructed step (every input at its
# capacity: MAX_SIGHTINGS sightings, MAX_FRAMES_PER_STEP frames, a full scan) may take a tenth
# of a 20 Hz control period on a 168 MHz part (the STM32F405), counting two cycles an
# instruction (flash wait states, 14-cycle VDIV/VSQRT; an M4F averages fewer). The rest of the
# period belongs to the drivers, interrupts and whatever else the board runs.
PART_HZ = 168_000_000
CONTROL_HZ = 20
CONTROLLER_SHARE = 0.10
CYCLES_PER_INSTRUCTION = 2
WORST_STEP_BUDGET = int(PART_HZ / CONTROL_HZ * CONTROLLER_SHARE / CYCLES_PER_INSTRUCTION)

# Hard targets of issue 8 (for 8 robots and 128 particles), and the worst step's budget.
COMMON_LIMITS = {
    # Static RAM and the stack of the control loop (what a control step needs below its caller).
    "ram_plus_stack_bytes": 16 * 1024,
    # The same at boot, while the Runner is built in place.
    "ram_plus_boot_stack_bytes": 16 * 1024,
    "control_step": 100_000,
    "control_step_worst": WORST_STEP_BUDGET,
}


class Image:
    """One chip's build of the firmware: how to build it, run it, and what it must meet."""

    def __init__(self, name, title, features, qemu, serial_report, flash_limit, prefix,
                 laser_less=False):
        self.name = name
        self.title = title
        self.features = features
        self.qemu = qemu
        # True: the report comes on a UART and the run never exits (this script ends it).
        self.serial_report = serial_report
        self.limits = dict(COMMON_LIMITS, flash_bytes=flash_limit)
        # True: also build, run and measure the laser-less robot image (figures `*_min`).
        self.laser_less = laser_less
        if laser_less:
            self.limits.update({"flash_bytes_min": LASER_LESS_FLASH,
                                "ram_plus_stack_bytes_min": COMMON_LIMITS["ram_plus_stack_bytes"],
                                "ram_plus_boot_stack_bytes_min":
                                    COMMON_LIMITS["ram_plus_boot_stack_bytes"]})
        # Where its figures live in expected/budget.json: "figures" or "<name>_figures".
        self.section = prefix


# The full image (laser perception, the corridor mission, both marker models) is for a
# 128 KiB-flash Cortex-M4F with room left for a board's drivers: at most 96 KiB of it.
FULL_IMAGE_FLASH = 96 * 1024
# The laser-less image (`cargo build --no-default-features --bin robot`: firmware-core without
# `laser` and `corridor`), for a wheeled robot without a laser or a legged dependent robot, is
# for a 64 KiB-flash part.
LASER_LESS_FLASH = 64 * 1024

IMAGES = [
    Image("mps2-an386", "mps2-an386", [],
          ["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
           "-semihosting-config", "enable=on,target=native", "-icount", "shift=0", "-kernel"],
          serial_report=False, flash_limit=FULL_IMAGE_FLASH, prefix="figures", laser_less=True),
    # QEMU connects its first -serial to USART1, the second to USART2 (the report's).
    Image("stm32f405", "STM32F405", ["--features", "stm32f405"],
          ["qemu-system-arm", "-machine", "netduinoplus2", "-cpu", "cortex-m4", "-display",
           "none", "-monitor", "none", "-serial", "null", "-serial", "stdio", "-icount",
           "shift=0", "-kernel"],
          serial_report=True, flash_limit=1024 * 1024, prefix="stm32f405_figures"),
]

# Figures compared with the expectation (lower is better): instruction counts and sizes.
BUDGET_PREFIXES = ("filter_", "formation_", "avoidance_", "perception_", "pose_", "control_step",
                   "size_", "fastmath_", "libm_")
BUDGET_SUFFIXES = ("_bytes", "_bytes_min")


def target_dir(image):
    """Where cargo puts the image's build: honours CARGO_TARGET_DIR and build.target-dir; each
    image but the first has its own directory below it (features change every crate's build)."""
    meta = subprocess.run(["cargo", "metadata", "--format-version", "1", "--no-deps"],
                          capture_output=True, text=True, check=True, cwd=HERE).stdout
    root = json.loads(meta)["target_directory"]
    return root if not image.features else os.path.join(root, image.name)


def elf_dir(image):
    return os.path.join(target_dir(image), TARGET, "release")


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


def qemu_report(image, elf):
    """Runs one ELF under QEMU: its output, its JSON lines and its exit status. A UART-reporting
    image never exits: the run ends at its first JSON line (or at the timeout)."""
    if not image.serial_report:
        proc = subprocess.run(image.qemu + [elf], capture_output=True, text=True,
                              timeout=QEMU_TIMEOUT_S)
        sys.stderr.write(proc.stderr)
        return proc.stdout, proc.returncode
    proc = subprocess.Popen(image.qemu + [elf], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True)
    out = []
    try:
        import selectors
        import time
        deadline = time.monotonic() + QEMU_TIMEOUT_S
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                break
            line = proc.stdout.readline()
            if not line:
                break
            out.append(line)
            if line.startswith("{"):
                break
    finally:
        proc.kill()
        _, err = proc.communicate()
        sys.stderr.write(err)
    # The report line is the result; the exit status says nothing (the run was ended).
    return "".join(out), 0


def run_binary(image, name):
    elf = os.path.join(elf_dir(image), name)
    print(f"+ qemu {image.name} {name}", flush=True)
    stdout, status = qemu_report(image, elf)
    lines = [l for l in stdout.splitlines() if l.startswith("{")]
    sys.stdout.write(stdout)
    if len(lines) != 1:
        sys.exit(f"{image.name} {name}: expected one JSON line, got {len(lines)} "
                 f"(exit status {status})")
    result = json.loads(lines[0])
    if result.get("pass") is not True:
        sys.exit(f"{image.name} {name}: FAILED on target: {result}")
    if status != 0:
        sys.exit(f"{image.name} {name}: exit status {status} (the on-target run failed)")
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


def robot_figures(elf, report, suffix=""):
    """The robot image's flash and RAM figures: from its ELF, and the stacks its run reported."""
    s = sections(elf)
    flash = s.get(".vector_table", 0) + s.get(".text", 0) + s.get(".rodata", 0) + s.get(".data", 0)
    static = s.get(".data", 0) + s.get(".bss", 0) + s.get(".uninit", 0)
    # The robot image's RAM: static, plus the stack a control step takes (measured below the
    # simulation loop's frame, which a real board's loop does not have) and, apart, at boot.
    figures = {"flash_bytes": flash, "static_ram_bytes": static,
               "ram_plus_stack_bytes": static + report["robot_step_stack_bytes"],
               "ram_plus_boot_stack_bytes": static + report["robot_boot_stack_bytes"]}
    if suffix:
        figures.update({k: report[k] for k in ("robot_step_stack_bytes",
                                               "robot_boot_stack_bytes")})
    return {k + suffix: v for k, v in figures.items()}


def measure(image):
    """Builds and runs one image: all its figures (and the laser-less robot image's, `*_min`)."""
    run(["cargo", "build", "--release", "--bins", "--target-dir", target_dir(image)]
        + image.features, cwd=HERE)
    figures = {}
    for name in BINARIES:
        result = run_binary(image, name)
        figures.update({k: v for k, v in result.items()
                        if isinstance(v, (int, float)) and not isinstance(v, bool)})
    figures.update(robot_figures(os.path.join(elf_dir(image), "robot"), figures))
    if image.laser_less:
        # Its own target directory: the features change every crate's build.
        less = Image(image.name, image.title, image.features, image.qemu, image.serial_report,
                     None, image.section)
        less_dir = os.path.join(target_dir(image), "laser-less")
        run(["cargo", "build", "--release", "--bin", "robot", "--no-default-features",
             "--target-dir", less_dir] + image.features, cwd=HERE)
        elf = os.path.join(less_dir, TARGET, "release", "robot")
        print(f"+ qemu {image.name} robot (laser-less)", flush=True)
        stdout, status = qemu_report(less, elf)
        sys.stdout.write(stdout)
        lines = [l for l in stdout.splitlines() if l.startswith("{")]
        if len(lines) != 1:
            sys.exit(f"{image.name} laser-less robot: expected one JSON line, got {len(lines)}")
        report = json.loads(lines[0])
        if report.get("pass") is not True or status != 0:
            sys.exit(f"{image.name} laser-less robot: FAILED on target: {report}")
        figures.update(robot_figures(elf, report, suffix="_min"))
    return figures


def check_limits(image, figures, waived, failures):
    print(f"\n {image.name}: target            measured      limit")
    for key, limit in image.limits.items():
        got = figures.get(key)
        verdict = "ok"
        waiver = waived.get(image.name, {}) if image.section != "figures" else waived
        if got is None:
            failures.append(f"{image.name} {key}: not measured")
            verdict = "NOT MEASURED"
        elif got > limit:
            verdict = "MISSED (waived: see known_misses)" if key in waiver else "MISSED"
            if key not in waiver:
                failures.append(f"{image.name} {key} = {got} exceeds the target {limit}")
        print(f" {key:<27} {got!s:>10} {limit:>10}  {verdict}"
              + (f"  ({100 * got / limit:.0f} % of it)" if got is not None and limit else ""))
        if key in waiver and got is not None and got <= limit:
            print(f"note: {image.name} {key} now meets its target: remove it from known_misses")


def check_expected(image, figures, want, failures):
    for key, expected in sorted(want.items()):
        got = figures.get(key)
        if got is None:
            failures.append(f"{image.name} {key}: expected {expected}, not measured")
        elif got > expected * (1 + TOLERANCE) and got - expected > 16:
            failures.append(f"{image.name} {key} = {got}: more than 10 % above the expected "
                            f"{expected}")
        elif got < expected * (1 - TOLERANCE):
            print(f"note: {image.name} {key} = {got} is well below the expected {expected}: "
                  "./check.py --bless")


# --- The README's tables, rendered from expected/budget.json -------------------------------

# (label, figure keys joined by " / ", unit). Every key must be in each image's figures.
BUDGET_ROWS = [
    ("flash (vector table + .text + .rodata + .data)", ["flash_bytes"], "B"),
    ("flash, laser-less image (`--no-default-features`)", ["flash_bytes_min"], "B"),
    ("static RAM (.data + .bss: the Runner with its Controller and ports)",
     ["static_ram_bytes"], "B"),
    ("stack of a control step / at boot (building the Runner in place)",
     ["robot_step_stack_bytes", "robot_boot_stack_bytes"], "B"),
    ("static RAM + stack of the control loop", ["ram_plus_stack_bytes"], "B"),
    ("static RAM + stack at boot", ["ram_plus_boot_stack_bytes"], "B"),
    ("laser-less image: static RAM / + stack of the control loop / + stack at boot",
     ["static_ram_bytes_min", "ram_plus_stack_bytes_min", "ram_plus_boot_stack_bytes_min"], "B"),
    ("**whole control step**, representative (odometry, 2 sightings, 1 frame): mean",
     ["control_step"], ""),
    ("control step, representative, worst of 40", ["control_step_representative_max"], ""),
    ("control step, closed loop (30 s), mean / worst, steps without a scan",
     ["control_step_closed_loop_mean", "control_step_closed_loop_max"], ""),
    ("control step, closed loop, mean / worst, steps with a scan (5 Hz)",
     ["control_step_closed_loop_scan_mean", "control_step_closed_loop_scan_max"], ""),
    ("**control step, worst constructed** (8 sightings, 8 frames, a scan): mean / worst",
     ["control_step_worst_mean", "control_step_worst"], ""),
    ("particle filter predict (128 particles) / per particle",
     ["filter_predict", "filter_predict_per_particle"], ""),
    ("particle filter update, range and bearing / per particle",
     ["filter_update", "filter_update_per_particle"], ""),
    ("particle filter update, range only (teammate, eq. 4)", ["filter_update_range_only"], ""),
    ("particle filter resample (systematic) / per particle",
     ["filter_resample", "filter_resample_per_particle"], ""),
    ("particle filter summary (estimate, validity, covariance)", ["filter_summary"], ""),
    ("formation step with one pose broadcast (eq. 10) / poll alone",
     ["formation_step", "formation_poll"], ""),
    ("avoidance, 1 obstacle / 8 obstacles", ["avoidance_1_obstacle", "avoidance_8_obstacles"],
     ""),
    ("laser scan to obstacles (181 beams) / narrow-passage detector",
     ["perception_extract_obstacles", "perception_narrow_passage"], ""),
    ("pose frame: encode + authenticate / verify + decode",
     ["pose_encode_authenticate", "pose_verify_decode"], ""),
    ("`size_of::<Controller<128>>()` / `Runner` on the ports",
     ["size_controller_bytes", "size_runner_bytes"], "B"),
]

FASTMATH_ROWS = [
    ("`fastmath::sin_cos` / `libm::sinf` + `libm::cosf`", ["fastmath_sin_cos", "libm_sinf_cosf"]),
    ("`fastmath::sqrt` (`VSQRT.F32`) / `libm::sqrtf`", ["fastmath_sqrt", "libm_sqrtf"]),
    ("`fastmath::atan2` (is `libm::atan2f`)", ["libm_atan2f"]),
    ("largest `sin_cos` error against libm, 10⁻⁹", ["fastmath_sin_cos_error_e9"]),
]

TABLE_START = "<!-- {name}: generated by `check.py --readme` from expected/budget.json -->"
TABLE_END = "<!-- end of {name} -->"


def number(v):
    return f"{v:,}" if isinstance(v, int) else f"{v:,.1f}"


def cell(figures, keys, unit, limits):
    if not all(k in figures for k in keys):
        return "—"
    text = " / ".join(number(figures[k]) for k in keys)
    if unit:
        text += f" {unit}"
    missed = [k for k in keys if k in limits and figures[k] > limits[k]]
    return text + (" (**missed**)" if missed else "")


def target_cell(keys, unit):
    limits = [(i.title, i.limits[k]) for i in IMAGES for k in keys if k in i.limits]
    if not limits:
        return ""
    if len({v for _, v in limits}) == 1:
        return f"≤ {number(limits[0][1])}{' ' + unit if unit else ''}"
    return "; ".join(f"{t}: ≤ {number(v)}{' ' + unit if unit else ''}" for t, v in limits)


def render_tables(expected):
    per_image = [expected.get(i.section, {}) for i in IMAGES]
    head = "| figure | " + " | ".join(i.title for i in IMAGES) + " | target |"
    rule = "| --- | " + " | ".join("---:" for _ in IMAGES) + " | ---: |"
    budget = [head, rule]
    for label, keys, unit in BUDGET_ROWS:
        cells = [cell(f, keys, unit, i.limits) for i, f in zip(IMAGES, per_image)]
        budget.append(f"| {label} | " + " | ".join(cells) + f" | {target_cell(keys, unit)} |")
    # The worst step's share of a control period on the part, from the figures.
    period = PART_HZ / CONTROL_HZ
    shares = []
    for f in per_image:
        worst = f.get("control_step_worst")
        shares.append("—" if worst is None else " / ".join(
            f"{100 * worst * cpi / period:.1f} %" for cpi in (1, CYCLES_PER_INSTRUCTION)))
    budget.append(f"| worst constructed step, share of a {CONTROL_HZ} Hz period at "
                  f"{PART_HZ // 1_000_000} MHz, at 1 / {CYCLES_PER_INSTRUCTION} cycles an "
                  "instruction | " + " | ".join(shares)
                  + f" | {100 * CONTROLLER_SHARE:.0f} % at {CYCLES_PER_INSTRUCTION} |")
    fastmath = ["| call | " + " | ".join(i.title for i in IMAGES) + " |",
                "| --- | " + " | ".join("---:" for _ in IMAGES) + " |"]
    for label, keys in FASTMATH_ROWS:
        cells = [cell(f, keys, "", {}) for f in per_image]
        fastmath.append(f"| {label} | " + " | ".join(cells) + " |")
    return {"budget table": "\n".join(budget), "fastmath table": "\n".join(fastmath)}


def readme_with_tables(text, tables):
    for name, table in tables.items():
        start, end = TABLE_START.format(name=name), TABLE_END.format(name=name)
        pattern = re.compile(re.escape(start) + r"\n(?:.*?\n)?" + re.escape(end), re.S)
        if not pattern.search(text):
            sys.exit(f"README.md has no {name} block ({start} ... {end})")
        text = pattern.sub(lambda _: f"{start}\n{table}\n{end}", text)
    return text


def write_readme(expected):
    text = open(README).read()
    new = readme_with_tables(text, render_tables(expected))
    if new != text:
        with open(README, "w") as f:
            f.write(new)
        print(f"wrote the tables of {README}")


def check_readme(expected, failures):
    text = open(README).read()
    if readme_with_tables(text, render_tables(expected)) != text:
        failures.append("README.md's tables are not expected/budget.json's: ./check.py --readme")


def main():
    expected = json.load(open(EXPECTED)) if os.path.exists(EXPECTED) else {}
    if "--readme" in sys.argv:
        write_readme(expected)
        return
    bless = "--bless" in sys.argv
    toolchain()
    qemu = IMAGES[0].qemu[0]
    if shutil.which(qemu) is None:
        sys.exit(f"check.py: {qemu} is not installed (Debian: apt-get install qemu-system-arm)")
    waived = expected.get("known_misses", {})
    failures = []
    measured = {}
    for image in IMAGES:
        figures = measure(image)
        measured[image.section] = figures
        print(json.dumps(figures, sort_keys=True))
    for image in IMAGES:
        check_limits(image, measured[image.section], waived, failures)
    if bless:
        os.makedirs(os.path.dirname(EXPECTED), exist_ok=True)
        out = {i.section: {k: v for k, v in sorted(measured[i.section].items()) if is_budget(k)}
               for i in IMAGES}
        out["known_misses"] = waived
        with open(EXPECTED, "w") as f:
            json.dump(out, f, indent=2, sort_keys=True)
            f.write("\n")
        print(f"wrote {EXPECTED}")
        write_readme(out)
    else:
        for image in IMAGES:
            check_expected(image, measured[image.section], expected.get(image.section, {}),
                           failures)
        check_readme(expected, failures)
    if failures:
        sys.exit("budget check failed:\n  " + "\n  ".join(failures))
    print("budgets ok")


if __name__ == "__main__":
    main()
