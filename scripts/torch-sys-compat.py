#!/usr/bin/env python3
"""A copy of torch-sys that builds against an older libtorch (for scripts/gpu-bundle.sh).

tch 0.26's generated C++ API (libtch/torch_api_generated.cpp) wraps every op
of libtorch 2.13; an older libtorch (a GPU host's PyTorch 2.11) lacks some of
them or declares them with other arguments, so torch-sys does not compile
against its headers. This copies torch-sys and, for each wrapper the older
headers reject, replaces the call inside its PROTECT(...) block with a throw:
the symbol stays (tch's Rust side links it), and calling it gives tch's usual
error naming the op and the libtorch version instead of a crash. The learner
calls none of these ops. Anything else that fails to compile (torch_api.cpp,
the hand-written part) is an error, printed as the compiler gives it.

    python3 scripts/torch-sys-compat.py TORCH_SYS_SRC LIBTORCH DEST VERSION

Prints the patched wrappers' names, one per line, on stdout.
"""

import re
import shutil
import subprocess
import sys
from pathlib import Path

GENERATED = "libtch/torch_api_generated.cpp"
HAND_WRITTEN = "libtch/torch_api.cpp"
ERROR = re.compile(r"^[^:]*torch_api_generated\.cpp:(\d+):\d+: error:", re.M)
WRAPPER = re.compile(r"^\S.*\b(atg_\w+)\(")
# Passes: the first stubs every wrapper the compiler rejects, the next checks
# the stubs compile; a third only in case the compiler stopped early.
PASSES = 3
USAGE = "usage: python3 scripts/torch-sys-compat.py TORCH_SYS_SRC LIBTORCH DEST VERSION"


def compile_errors(dest: Path, libtorch: Path, source: str) -> str:
    """The compiler's errors for `source` against `libtorch`'s headers ('' when it compiles)."""
    cmd = [
        "c++", "-fsyntax-only", "-std=c++17", "-w", "-fmax-errors=0",
        "-D_GLIBCXX_USE_CXX11_ABI=1", "-DGLOG_USE_GLOG_EXPORT",
        "-I", str(libtorch / "include"),
        "-I", str(libtorch / "include/torch/csrc/api/include"),
        source,
    ]
    done = subprocess.run(cmd, cwd=dest, capture_output=True, text=True)
    return "" if done.returncode == 0 else done.stderr


def enclosing_protect(lines: list[str], line: int) -> tuple[str, int, int]:
    """The wrapper's name and the first and last line inside the PROTECT block around `line`."""
    start = line
    while start > 0 and lines[start].strip() != "PROTECT(":
        start -= 1
    end = line
    while end < len(lines) and lines[end].rstrip() != "  )":
        end += 1
    match = WRAPPER.match(lines[start - 1]) if start > 0 else None
    if match is None or end >= len(lines):
        sys.exit(f"torch-sys-compat: line {line + 1} of {GENERATED} is not inside a generated wrapper")
    return match.group(1), start + 1, end - 1


def stub(lines: list[str], errors: str, version: str) -> list[str]:
    """Replaces the PROTECT bodies of the wrappers with errors by a throw; returns their names."""
    blocks = {}
    for number in sorted({int(n) - 1 for n in ERROR.findall(errors)}):
        name, first, last = enclosing_protect(lines, number)
        blocks[first] = (name, last)
    for first in sorted(blocks, reverse=True):
        name, last = blocks[first]
        message = f"{name}: this op is not in libtorch {version} (tch 0.26 wraps libtorch 2.13)"
        lines[first:last + 1] = [f'    throw std::runtime_error("{message}");\n']
    return [name for name, _ in blocks.values()]


def main() -> None:
    if len(sys.argv) != 5:
        sys.exit(USAGE)
    src, libtorch, dest, version = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4]
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(src, dest)
    # A registry crate carries its checksum file; a path dependency has none to check.
    (dest / ".cargo-checksum.json").unlink(missing_ok=True)
    errors = compile_errors(dest, libtorch, HAND_WRITTEN)
    if errors:
        sys.exit(f"torch-sys-compat: {HAND_WRITTEN} does not compile against libtorch {version}:\n{errors}")
    patched = []
    for _ in range(PASSES):
        errors = compile_errors(dest, libtorch, GENERATED)
        if not errors:
            print("\n".join(sorted(patched)))
            return
        if not ERROR.search(errors):
            sys.exit(f"torch-sys-compat: {GENERATED} fails to compile:\n{errors}")
        path = dest / GENERATED
        lines = path.read_text().splitlines(keepends=True)
        patched += stub(lines, errors, version)
        path.write_text("".join(lines))
    sys.exit(f"torch-sys-compat: {GENERATED} still fails after {PASSES} passes:\n{errors}")


if __name__ == "__main__":
    main()
