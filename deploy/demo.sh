#!/usr/bin/env bash
# The main job: sets up if needed, brings the networked instrument up (RouDi + afm-plant,
# afm-controller, afm-scan, afm-tuner), submits the default job (calibration steps on thesis-rig,
# examples/jobs/calibration-steps.json) over DDS, waits for it, prints where the image and the
# summary are, and takes the instrument down again (also on failure).
#   ./deploy/demo.sh             the instrument job (results in out/demo/instrument/)
#   ./deploy/demo.sh --figures   also regenerate the thesis figures of the instrument model
#                                (afm demo, one folder per figure in out/demo/)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$here/deploy/setup.sh"
cd "$here"
afm=./build/bin/afm
figures=0
for a in "$@"; do
  case "$a" in
    --figures) figures=1 ;;
    *) echo "demo.sh: unknown option $a (allowed: --figures)" >&2; exit 2 ;;
  esac
done
out=out/demo/instrument
rm -rf "$out"
started=0
cleanup() { if [ "$started" = 1 ]; then "$afm" down; fi; }
trap cleanup EXIT
"$afm" up --data out/instrument
started=1
"$afm" submit examples/jobs/calibration-steps.json --wait --out "$out"
echo
echo "image:    $here/$out/trace_height.png  (Gwyddion: $out/trace_height.gsf; all channels *.gsf)"
echo "summary:  $here/$out/summary.json"
if [ "$figures" = 1 ]; then
  "$afm" demo --out out/demo
fi
