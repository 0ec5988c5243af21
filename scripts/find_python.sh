#!/usr/bin/env bash
# Print the path of a Python 3.12 interpreter on this machine, or explain and exit 1.
# Order: $PYTHON, python3.12 on PATH, pyenv's versions, common install prefixes.
set -u
is_312() { [ -x "$1" ] && "$1" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 12) else 1)' 2>/dev/null; }
candidates=()
[ -n "${PYTHON:-}" ] && candidates+=("$PYTHON")
command -v python3.12 >/dev/null 2>&1 && candidates+=("$(command -v python3.12)")
for d in "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.12*/bin/python3.12; do candidates+=("$d"); done
candidates+=(/usr/local/bin/python3.12 /usr/bin/python3.12 /opt/homebrew/bin/python3.12 /opt/python/3.12/bin/python3.12)
command -v python3 >/dev/null 2>&1 && candidates+=("$(command -v python3)")
for c in "${candidates[@]}"; do
  if is_312 "$c"; then echo "$c"; exit 0; fi
done
echo "siamgrasp needs Python 3.12 and none was found (looked at \$PYTHON, python3.12 on PATH, pyenv versions, /usr/local/bin, /usr/bin)." >&2
echo "Install Python 3.12 (e.g. 'pyenv install 3.12' or your package manager) or set PYTHON=/path/to/python3.12." >&2
exit 1
