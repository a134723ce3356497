#!/usr/bin/env bash
# The tree's C++ is formatted by .clang-format (clang-format 14, Debian 12). Exits 1 and names the
# files that differ. `deploy/check-format.sh --fix` formats them in place.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
cf="$(command -v clang-format-14 || command -v clang-format || true)"
if [ -z "$cf" ]; then echo "check-format: clang-format not installed (deploy/setup.sh installs it)"; exit 1; fi
mapfile -t files < <(git ls-files -- '*.cpp' '*.hpp' '*.h' '*.cc' | grep -v '^build/')
if [ "${1:-}" = "--fix" ]; then
  "$cf" -i "${files[@]}"; echo "check-format: formatted ${#files[@]} files"; exit 0
fi
bad=()
for f in "${files[@]}"; do
  "$cf" --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  echo "check-format: ${#bad[@]} files differ from .clang-format (run deploy/check-format.sh --fix):"
  printf '  %s\n' "${bad[@]}"; exit 1
fi
echo "check-format: ${#files[@]} files formatted"
