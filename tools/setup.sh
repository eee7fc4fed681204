#!/usr/bin/env bash
# Everything a fresh Debian machine with the Rust toolchain and Python 3 + pip needs, beyond
# what cargo fetches: Debian packages (urdfdom's check_urdf, used by the model tests; libudev's
# headers and pkg-config, which gilrs needs to build the teleop's gamepad support) and the
# pinned MuJoCo shared library in .deps/ (tools/setup-deps.sh). Rendering logs to video
# (`artemis-analyze render`) needs an OpenGL context without a display or GPU: Mesa's EGL
# with its software device (llvmpipe: libegl1, libegl-mesa0, libgl1-mesa-dri; libgl1 is the
# libGL.so.1 MuJoCo loads its GL functions from), ffmpeg to encode MP4 and GIF, and a
# TrueType font for the text (fonts-dejavu-core). Idempotent.
#
# `tools/setup.sh --qp-compare` also installs the offline QP solver comparison's Python packages
# (tools/qp-compare/requirements.txt) into the project-local .venv/ (tools/qp-compare/setup.sh);
# the tests do not need them.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

apt_packages=(liburdfdom-tools libudev-dev pkg-config
    libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri ffmpeg fonts-dejavu-core)
missing=()
for p in "${apt_packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
    sudo=""
    [[ $(id -u) -ne 0 ]] && sudo="sudo"
    echo "setup: installing Debian packages: ${missing[*]}"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi

"$root/tools/setup-deps.sh"

for arg in "$@"; do
    case "$arg" in
        --qp-compare) "$root/tools/qp-compare/setup.sh" ;;
        *) echo "setup: unknown option $arg (known: --qp-compare)" >&2; exit 2 ;;
    esac
done
