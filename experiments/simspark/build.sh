#!/usr/bin/env bash
# Build SimSpark (spark 0.3.x) + rcssserver3d 0.7.x headless on Debian 12 (bookworm).
#
# Source: the UNSWComputing/SimSpark tree at commit 93a49852 ("Prepare rcssserver3d 0.7.0
# release", 2017-07-11; its CMakeLists already says 0.7.1 / spark 0.3.0). It holds the
# subprojects spark/ and rcssserver3d/ (plus rsgedit/ and simspark-utilities/, not built).
#
# Usage (as root, or with sudo for apt-get):
#     SRC=/work/simspark/src PREFIX=/work/simspark/prefix bash build.sh
# To export the tree from a bare git mirror first, also set MIRROR (the git dir):
#     MIRROR=/work/.mirror/UNSWComputing+SimSpark/repo SRC=... bash build.sh
# Logs go to $LOGS (default $WORK/logs); builds to $BUILD (default $WORK/build).
#
# Patches (under patches/ beside this script) - one, for CMake only:
#   0001-spark-skip-qt-plugins-without-qt4.patch: spark/plugin/CMakeLists.txt built the
#       inputqt/openglsysqt plugins even when Qt4 was not found (Debian 12 has no Qt4),
#       failing with "inputqt.cpp:23:10: fatal error: QKeyEvent: No such file or directory".
# Nothing else needed patching: GCC 12, Boost 1.74, Ruby 3.1 and ODE 0.16 (double) compile
# the 2017 code as is (spark forces -std=gnu++11; rcssserver3d uses GCC's default gnu++17).
# Carbon (the Qt GUI) is disabled with -DBUILD_CARBON=OFF; wxWidgets and FMOD are optional
# and absent. OpenGL/SDL/DevIL/freetype headers are still required by spark's CMake (the
# kerosin library links them) but nothing opens a window at run time.
#
# Run-time configuration (sync mode etc.) is not done here: see agent.py write_sync_config().
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
WORK="${WORK:-/work/simspark}"
SRC="${SRC:-$WORK/src}"
PREFIX="${PREFIX:-$WORK/prefix}"
BUILD="${BUILD:-$WORK/build}"
LOGS="${LOGS:-$WORK/logs}"
JOBS="${JOBS:-2}"
COMMIT="${COMMIT:-93a4985274afa187afe39b0f46e48385a23b028f}"

mkdir -p "$LOGS" "$BUILD" "$PREFIX"

step() { echo "== $*"; }

# 0. sources ------------------------------------------------------------------------
if [ -n "${MIRROR:-}" ] && [ ! -d "$SRC/spark" ]; then
    step "export $COMMIT from $MIRROR to $SRC"
    mkdir -p "$SRC"
    git -C "$MIRROR" archive "$COMMIT" | tar -x -C "$SRC"
fi
[ -f "$SRC/spark/CMakeLists.txt" ] && [ -f "$SRC/rcssserver3d/CMakeLists.txt" ] || {
    echo "no spark/ and rcssserver3d/ under SRC=$SRC" >&2; exit 2; }

# 1. Debian build dependencies --------------------------------------------------------
step "apt-get install build dependencies (log: $LOGS/00_apt.log)"
export DEBIAN_FRONTEND=noninteractive
{
    apt-get update
    apt-get install -y --no-install-recommends \
        cmake make g++ pkg-config \
        libode-dev \
        ruby ruby-dev \
        libboost-thread-dev libboost-regex-dev libboost-system-dev libboost-date-time-dev \
        libfreetype-dev libdevil-dev libsdl1.2-dev libgl-dev libglu1-mesa-dev zlib1g-dev
} > "$LOGS/00_apt.log" 2>&1

# 2. patches (idempotent) -------------------------------------------------------------
for p in "$HERE"/patches/*.patch; do
    [ -e "$p" ] || continue
    if patch -d "$SRC" -p1 -R -s -f --dry-run < "$p" > /dev/null 2>&1; then
        step "patch already applied: $(basename "$p")"
    else
        step "apply $(basename "$p")"
        patch -d "$SRC" -p1 -N < "$p"
    fi
done

# 3. spark ----------------------------------------------------------------------------
step "spark: cmake (log: $LOGS/01_spark_cmake.log)"
mkdir -p "$BUILD/spark"
cmake -S "$SRC/spark" -B "$BUILD/spark" \
    -DCMAKE_INSTALL_PREFIX="$PREFIX" -DCMAKE_BUILD_TYPE=Release \
    -DBUILD_CARBON=OFF \
    -DCMAKE_INSTALL_RPATH="$PREFIX/lib/simspark" \
    > "$LOGS/01_spark_cmake.log" 2>&1
step "spark: make -j$JOBS (log: $LOGS/02_spark_make.log, about 4 min on 2 cores)"
make -C "$BUILD/spark" -j"$JOBS" > "$LOGS/02_spark_make.log" 2>&1
step "spark: make install (log: $LOGS/03_spark_install.log)"
make -C "$BUILD/spark" install > "$LOGS/03_spark_install.log" 2>&1

# 4. rcssserver3d ---------------------------------------------------------------------
export PATH="$PREFIX/bin:$PATH"   # FindSpark.cmake uses spark-config
step "rcssserver3d: cmake (log: $LOGS/04_rcss_cmake.log)"
mkdir -p "$BUILD/rcssserver3d"
cmake -S "$SRC/rcssserver3d" -B "$BUILD/rcssserver3d" \
    -DCMAKE_INSTALL_PREFIX="$PREFIX" -DCMAKE_BUILD_TYPE=Release \
    > "$LOGS/04_rcss_cmake.log" 2>&1
step "rcssserver3d: make -j$JOBS (log: $LOGS/05_rcss_make.log, about 1.5 min)"
make -C "$BUILD/rcssserver3d" -j"$JOBS" > "$LOGS/05_rcss_make.log" 2>&1
step "rcssserver3d: make install (log: $LOGS/06_rcss_install.log)"
make -C "$BUILD/rcssserver3d" install > "$LOGS/06_rcss_install.log" 2>&1

# 5. smoke check ----------------------------------------------------------------------
step "check: $PREFIX/bin/rcssserver3d --help"
TMPHOME="$(mktemp -d)"
( HOME="$TMPHOME" LD_LIBRARY_PATH="$PREFIX/lib/simspark:$PREFIX/lib/rcssserver3d" \
    "$PREFIX/bin/rcssserver3d" --help 2>/dev/null || true ) | grep "rcssserver3d (formerly"
rm -rf "$TMPHOME"
echo "built: $PREFIX/bin/rcssserver3d"
