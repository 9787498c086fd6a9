#!/usr/bin/env bash
# Installs the Debian packages translucent needs, and only those that are missing.
# Idempotent: a second run installs nothing and makes no network access.
#   scripts/install-deps.sh          install what is missing (needs root or sudo)
#   scripts/install-deps.sh --check  exit 0 when nothing is missing, 1 otherwise
#   --fuzz (with either)             also clang and libFuzzer, for make fuzz
set -euo pipefail

check=0 fuzz=0
for arg in "$@"; do
  case $arg in
    --check) check=1 ;;
    --fuzz) fuzz=1 ;;
    *)
      echo "install-deps: error: unknown option '$arg'; use --check and/or --fuzz" >&2
      exit 2
      ;;
  esac
done

packages=(
  build-essential cmake pkg-config
  libopenexr-dev
  libopencv-dev libxcb1-dev
  libaravis-dev aravis-tools libusb-1.0-0-dev
  libhdf5-dev hdf5-tools
  nlohmann-json3-dev
  libceres-dev libeigen3-dev
  libpagmo-dev
  libopenblas-openmp-dev
  libcli11-dev
  # the factor tools' processes under mpirun (cmake -DTL_MPI=ON, the default; docs/scaling.md)
  openmpi-bin libopenmpi-dev
  libssl-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libpng-dev
  bats bats-support bats-assert bats-file jq
  # the projector window's tests: an X server without a screen, screenshots, PNGs in Python
  xvfb x11-apps python3-pil
  python3 python3-jsonschema
  # make results: scikit-learn's NMF as the outside anchor (scripts/sklearn_nmf.py), the curve
  python3-numpy python3-h5py python3-sklearn python3-matplotlib
  # report.html checked in a real browser (tests/browser_check.py); the man pages (pandoc)
  chromium chromium-driver python3-selenium pandoc
  # examples/python checks its Rd against relight's EXR output, read with OpenCV
  python3-opencv
)

if ((fuzz)); then
  # make fuzz: clang 14 with libFuzzer and the sanitizer runtimes, and clang's OpenMP.
  packages+=(clang-14 libclang-rt-14-dev libomp-14-dev)
fi

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ $status == "install ok installed" ]] || missing+=("$p")
done

if ((check)); then
  if ((${#missing[@]})); then
    echo "missing: ${missing[*]}" >&2
    exit 1
  fi
  exit 0
fi

if ((${#missing[@]} == 0)); then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
sudo=()
if ((EUID != 0)); then
  command -v sudo >/dev/null || {
    echo "install-deps: error: not root and no sudo; install as root: apt-get install ${missing[*]}" >&2
    exit 1
  }
  sudo=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -q
"${sudo[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
