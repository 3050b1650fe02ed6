#!/usr/bin/env bash
# Formats qm's C++ with clang-format and the repository's .clang-format, or with --check lists the
# files that do not follow it (exit 1). Generated code (build dirs) is not ours and is skipped.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
cf="${CLANG_FORMAT:-clang-format}"
command -v "$cf" >/dev/null || { echo "format: $cf is not installed (Debian package clang-format)" >&2; exit 2; }
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files '*.cpp' '*.hpp')
else
  mapfile -t files < <(find . -path ./build -prune -o -path './build-*' -prune -o -path ./.deps -prune -o \
                            \( -name '*.cpp' -o -name '*.hpp' \) -print | sort)
fi
if [ "${1:-}" = "--check" ]; then
  bad=()
  for f in "${files[@]}"; do
    "$cf" --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
  done
  if [ ${#bad[@]} -gt 0 ]; then
    echo "format: ${#bad[@]} of ${#files[@]} files do not follow .clang-format (run ./qm format):" >&2
    printf '  %s\n' "${bad[@]}" >&2
    exit 1
  fi
  echo "format: ${#files[@]} files follow .clang-format"
else
  "$cf" -i "${files[@]}"
  echo "format: ${#files[@]} files formatted"
fi
