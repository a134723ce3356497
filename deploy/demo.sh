#!/usr/bin/env bash
# The main job: sets up if needed, then regenerates the thesis figures of the instrument model
# for the built-in default instrument (CSV + SVG in out/demo/). Later issues extend this job.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$here/deploy/setup.sh"
cd "$here"
exec ./build/bin/afm demo --out out/demo "$@"
