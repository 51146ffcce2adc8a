#!/usr/bin/env bash
# Installs evortho from the build tree into a temporary prefix, builds the
# external consumer project against it with find_package(evortho), runs it.
set -euo pipefail
BUILD_DIR=$1
SOURCE_DIR=$2
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
cmake --install "$BUILD_DIR" --prefix "$TMP/prefix" > "$TMP/install.log"
test -f "$TMP/prefix/include/evortho/evortho.h"
# The installed headers carry no solver or IO library types (issue 16).
if grep -rnE '#include <(ceres|flann|hdf5|H5[A-Za-z]*\.h|gdal|cpl_|ogr_|opencv2/flann)' "$TMP/prefix/include/evortho"; then
  echo "installed headers include Ceres, FLANN, HDF5 or GDAL headers (above)"; exit 1
fi
if grep -rnE '\b(ceres|cvflann|cv::flann|hid_t|GDALDataset)\b' "$TMP/prefix/include/evortho" | grep -v '^[^:]*:[0-9]*: *//'; then
  echo "installed headers name Ceres, FLANN, HDF5 or GDAL types (above)"; exit 1
fi
test -f "$TMP/prefix/lib/cmake/evortho/evorthoConfig.cmake" || test -f "$TMP/prefix/lib/x86_64-linux-gnu/cmake/evortho/evorthoConfig.cmake"
cmake -S "$SOURCE_DIR/tests/tools/consumer" -B "$TMP/consumer" -DCMAKE_PREFIX_PATH="$TMP/prefix" -DCMAKE_BUILD_TYPE=Release > "$TMP/configure.log"
cmake --build "$TMP/consumer" -j 2 > "$TMP/build.log" || { cat "$TMP/build.log"; exit 1; }
LD_LIBRARY_PATH="$TMP/prefix/lib:$TMP/prefix/lib/x86_64-linux-gnu:${LD_LIBRARY_PATH:-}" \
  "$TMP/consumer/consumer" "$SOURCE_DIR/examples/caliterra" "$TMP/out.tif"
test -f "$TMP/out.tif"
echo "consumer OK"
