#!/usr/bin/env bash
# Provides libtorch 2.13.0 for tch 0.26 (crate l2e-learner) and prints the
# directory to export as LIBTORCH on its last stdout line.
#
#   export LIBTORCH="$(bash scripts/libtorch.sh | tail -1)"
#   bash scripts/libtorch.sh --print     # print the directory, download nothing
#
# Order of preference:
#   1. $LIBTORCH when it already holds lib/libtorch_cpu.so (left as it is);
#   2. a full torch==2.13.0 with CUDA available (GPU host), importable by python3 or
#      installed by this script into ${L2E_CACHE}/torch-venv when nvidia-smi lists a
#      GPU: that install's directory (torch/{lib,include,share}), libtorch_cuda included;
#   3. otherwise a CPU unpack in ${L2E_CACHE:-/var/cache/l2e}/libtorch-2.13.0 made
#      from the PyPI wheels (torch, nvidia-cuda-runtime, nvidia-cuda-cupti) kept in
#      ${L2E_CACHE}/wheels. libtorch_cpu.so needs libcudart.so.13 and libcupti.so.13
#      even on CPU; they are copied next to it. libtorch_cuda.so is left out, and the
#      wheel's libtorch.so (a forwarder that needs libtorch_cuda.so) is replaced by a
#      forwarder to libtorch_cpu.so + libc10.so, so nothing CUDA is linked.
#
# Idempotent: a finished unpack carries a .complete marker and is reused; the
# work happens in a temporary directory renamed into place, under a lock.
set -euo pipefail

TORCH_VERSION=2.13.0
# The versions torch 2.13.0 pins through cuda-toolkit[cudart,cupti]==13.0.3.
CUDART_VERSION=13.0.96
CUPTI_VERSION=13.0.85

print_only=0
case "${1:-}" in
    --print) print_only=1 ;;
    "") ;;
    *) echo "usage: $0 [--print]" >&2; exit 2 ;;
esac

L2E_CACHE="${L2E_CACHE:-/var/cache/l2e}"
if ! mkdir -p "$L2E_CACHE" 2>/dev/null || [ ! -w "$L2E_CACHE" ]; then
    L2E_CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/l2e"
    mkdir -p "$L2E_CACHE"
fi
wheels="$L2E_CACHE/wheels"
dest="$L2E_CACHE/libtorch-$TORCH_VERSION"
python="${PYTHON:-python3}"

# 1. An explicit LIBTORCH that looks like a libtorch.
if [ -n "${LIBTORCH:-}" ] && [ -f "$LIBTORCH/lib/libtorch_cpu.so" ]; then
    echo "$LIBTORCH"
    exit 0
fi

# 2. A full torch with CUDA on this host: python3's own, or one this script
#    installs into $L2E_CACHE/torch-venv on a host with an NVIDIA GPU
#    (L2E_LIBTORCH_CUDA=1 forces that install, =0 skips it; about 3 GB of wheels).
full_torch() { # full_torch PYTHON: print torch's directory if it has CUDA at work
    "$1" - 2>/dev/null <<EOF
import pathlib, torch
assert torch.__version__.split("+")[0] == "$TORCH_VERSION"
assert torch.cuda.is_available()
d = pathlib.Path(torch.__file__).parent
assert (d / "lib" / "libtorch_cuda.so").exists()
print(d)
EOF
}
venv="$L2E_CACHE/torch-venv"
for py in "$python" "$venv/bin/python"; do
    if command -v "$py" >/dev/null 2>&1 && full="$(full_torch "$py")"; then
        echo "using the full torch install at $full (CUDA available)" >&2
        echo "$full"
        exit 0
    fi
done
want_cuda="${L2E_LIBTORCH_CUDA:-auto}"
if [ "$want_cuda" = auto ]; then
    want_cuda=0
    if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
        want_cuda=1
    fi
fi
if [ "$want_cuda" = 1 ] && [ "$print_only" = 0 ]; then
    echo "GPU host: installing torch==$TORCH_VERSION with CUDA into $venv" >&2
    start=$SECONDS
    [ -x "$venv/bin/python" ] || "$python" -m venv "$venv" >&2
    "$venv/bin/python" -m pip install --quiet "torch==$TORCH_VERSION" >&2
    echo "installed in $((SECONDS - start)) s" >&2
    if full="$(full_torch "$venv/bin/python")"; then
        echo "using the full torch install at $full (CUDA available)" >&2
        echo "$full"
        exit 0
    fi
    echo "torch in $venv does not see CUDA; falling back to the CPU unpack" >&2
fi

# 3. The CPU unpack.
if [ "$print_only" = 1 ] || [ -f "$dest/.complete" ]; then
    echo "$dest"
    exit 0
fi

mkdir -p "$wheels"
exec 9>"$L2E_CACHE/libtorch.lock"
flock 9
if [ -f "$dest/.complete" ]; then
    echo "$dest"
    exit 0
fi

fetch() { # fetch NAME VERSION: download a wheel (no dependencies) into the cache
    local name="$1" version="$2" norm
    norm="$(echo "$name" | tr '-' '_')"
    if compgen -G "$wheels/${norm}-${version}-*.whl" >/dev/null; then
        return
    fi
    echo "downloading $name==$version" >&2
    local start=$SECONDS
    "$python" -m pip download --quiet --no-deps --only-binary=:all: \
        -d "$wheels" "$name==$version" >&2
    echo "downloaded $name==$version in $((SECONDS - start)) s" >&2
}
fetch torch "$TORCH_VERSION"
fetch nvidia-cuda-runtime "$CUDART_VERSION"
fetch nvidia-cuda-cupti "$CUPTI_VERSION"

tmp="$(mktemp -d "$L2E_CACHE/libtorch-unpack.XXXXXX")"
chmod 755 "$tmp"
trap 'rm -rf "$tmp"' EXIT
echo "unpacking libtorch $TORCH_VERSION (CPU) into $dest" >&2
"$python" - "$wheels" "$tmp" "$TORCH_VERSION" "$CUDART_VERSION" "$CUPTI_VERSION" <<'EOF'
import glob, os, shutil, sys, zipfile
wheels, out, tv, rv, pv = sys.argv[1:]
lib = os.path.join(out, "lib")
os.makedirs(lib)

def one(pattern):
    found = sorted(glob.glob(os.path.join(wheels, pattern)))
    if not found:
        sys.exit(f"no wheel matches {pattern} in {wheels}")
    return found[-1]

def copy_member(z, member, target):
    os.makedirs(os.path.dirname(target), exist_ok=True)
    with z.open(member) as src, open(target, "wb") as dst:
        shutil.copyfileobj(src, dst, 1 << 20)

cpu_libs = {"libc10.so", "libtorch_cpu.so", "libgomp.so.1"}
with zipfile.ZipFile(one(f"torch-{tv}-*.whl")) as z:
    for info in z.infolist():
        name = info.filename
        if info.is_dir() or not name.startswith("torch/"):
            continue
        rel = name[len("torch/"):]
        top = rel.split("/", 1)[0]
        if top in ("include", "share"):
            copy_member(z, name, os.path.join(out, rel))
        elif top == "lib" and os.path.basename(rel) in cpu_libs and rel.count("/") == 1:
            copy_member(z, name, os.path.join(out, rel))
for pattern, so in ((f"nvidia_cuda_runtime-{rv}-*.whl", "libcudart.so.13"),
                    (f"nvidia_cuda_cupti-{pv}-*.whl", "libcupti.so.13")):
    with zipfile.ZipFile(one(pattern)) as z:
        member = next((n for n in z.namelist() if n.endswith("/lib/" + so)), None)
        if member is None:
            sys.exit(f"{so} not found in {pattern}")
        copy_member(z, member, os.path.join(lib, so))
for f in os.listdir(lib):
    os.chmod(os.path.join(lib, f), 0o755)
with open(os.path.join(out, "build-version"), "w") as f:
    f.write(tv + "\n")
EOF

# libgomp.so for -lgomp at link time (torch-sys asks for it), the wheel's copy.
ln -s libgomp.so.1 "$tmp/lib/libgomp.so"
# libtorch.so: torch-sys links -ltorch; the wheel's one needs libtorch_cuda.so.
"${CC:-cc}" -shared -o "$tmp/lib/libtorch.so" -x c /dev/null \
    -Wl,-soname,libtorch.so -L"$tmp/lib" -Wl,--no-as-needed -ltorch_cpu -lc10 \
    -Wl,-rpath,'$ORIGIN'

# Everything libtorch_cpu.so and libtorch.so need must resolve, CUDA runtime included.
missing="$(ldd "$tmp/lib/libtorch.so" "$tmp/lib/libtorch_cpu.so" "$tmp/lib/libcupti.so.13" \
    | grep 'not found' || true)"
if [ -n "$missing" ]; then
    echo "libtorch unpack is missing libraries:" >&2
    echo "$missing" >&2
    exit 1
fi
resolved="$(ldd "$tmp/lib/libtorch_cpu.so")"
for so in libcudart.so.13 libcupti.so.13 libgomp.so.1 libc10.so; do
    if ! grep -qF "$so => $tmp/lib/$so" <<<"$resolved"; then
        echo "libtorch_cpu.so does not take $so from the unpack" >&2
        exit 1
    fi
done

touch "$tmp/.complete"
rm -rf "$dest"
mv "$tmp" "$dest"
trap - EXIT
echo "libtorch $TORCH_VERSION ready in $dest ($(du -sh "$dest" | cut -f1))" >&2
echo "$dest"
