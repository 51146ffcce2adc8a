#!/usr/bin/env bash
# Memory and time of a whole `evortho build` on 12 MP photos (issue 22 item 3:
# 18 images of 12 MP must build in <= 1 GB peak RSS).
#
#   bench/large_images.sh [BUILD_DIR] [N_IMAGES] [THREADS] [-- extra build args]
#
# The photos are the first N_IMAGES (default 18) of examples/caliterra (real
# 1000x750 photos of the 4000x3000 originals) scaled 4x to 4000x3000 with
# Lanczos (ImageMagick), their EXIF copied with exiftool and the pixel size
# tags scaled (ExifImageWidth/Height, FocalPlaneX/YResolution), so that the
# build sees 12 MP JPEGs with the same GPS and focal length. Upscaled photos
# carry no detail finer than the originals: the figure is about memory and
# time per pixel, not about what 12 MP optics would resolve. Needs
# /usr/bin/convert (imagemagick) and exiftool (libimage-exiftool-perl); not a
# test. Prints wall, CPU, peak RSS and the report's registered count and
# per-stage peaks; the load average at the start and the end.
set -euo pipefail
BUILD=${1:-build}
N=${2:-18}
THREADS=${3:-2}
shift $(( $# > 3 ? 3 : $# ))
[ "${1:-}" = "--" ] && shift
SRC=${SRC:-examples/caliterra}
WORK=${WORK:-/tmp/evortho_large_images}
EVORTHO="$BUILD/tools/evortho"
[ -x /usr/bin/convert ] || { echo "imagemagick not installed (apt-get install imagemagick)"; exit 1; }
command -v exiftool >/dev/null || { echo "exiftool not installed (apt-get install libimage-exiftool-perl)"; exit 1; }
[ -x "$EVORTHO" ] || { echo "build the CLI first ($EVORTHO)"; exit 1; }

IMAGES="$WORK/images_4000x3000"
mkdir -p "$IMAGES"
for f in $(ls "$SRC"/*.jpg | head -n "$N"); do
  out="$IMAGES/$(basename "$f")"
  [ -s "$out" ] && continue
  /usr/bin/convert "$f" -filter Lanczos -resize 400% -quality 92 "$out.tmp.jpg"
  exiftool -q -q -overwrite_original -TagsFromFile "$f" -all:all "$out.tmp.jpg"
  w=$(exiftool -s3 -ExifImageWidth "$f"); h=$(exiftool -s3 -ExifImageHeight "$f")
  fx=$(exiftool -s3 -n -FocalPlaneXResolution "$f"); fy=$(exiftool -s3 -n -FocalPlaneYResolution "$f")
  exiftool -q -q -overwrite_original -ExifImageWidth=$((w * 4)) -ExifImageHeight=$((h * 4)) \
    -FocalPlaneXResolution="$(awk -v v="$fx" 'BEGIN{print v*4}')" \
    -FocalPlaneYResolution="$(awk -v v="$fy" 'BEGIN{print v*4}')" "$out.tmp.jpg"
  mv "$out.tmp.jpg" "$out"
done
echo "images: $(ls "$IMAGES" | wc -l) x $(exiftool -s3 -ImageSize "$(ls "$IMAGES"/*.jpg | head -1)"), threads $THREADS"
echo "start $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"
rm -rf "$WORK/out" && mkdir -p "$WORK/out"
/usr/bin/time -v "$EVORTHO" --threads "$THREADS" build "$IMAGES" -o "$WORK/out/mosaic.tif" \
  --work "$WORK/out/work" "$@" > "$WORK/out/build.log" 2> "$WORK/out/build.err" || {
  tail -20 "$WORK/out/build.err"; exit 1; }
echo "end   $(date -u +%FT%TZ), load: $(uptime | sed 's/.*load average: //')"
grep -E "Elapsed \(wall|User time|System time|Maximum resident" "$WORK/out/build.err" | sed 's/^\s*/  /'
grep -E "registered|peak|rmse" "$WORK/out/build.err" | grep -v "^\s*$" | tail -15
