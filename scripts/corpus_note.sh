#!/usr/bin/env bash
# Last line of `make test`: whether the full .nl corpus was tested or skipped (the vendored
# files in tests/data/nl are always tested). Same lookup as tests/common/mod.rs.
cd "$(dirname "$0")/.."
if [ -n "${DMOC_NL_CORPUS:-}" ]; then
  echo "full .nl corpus: tested ($DMOC_NL_CORPUS)"
elif [ -d ../shared/nl ]; then
  echo "full .nl corpus: tested ($(cd ../shared/nl && pwd))"
else
  echo "full .nl corpus: SKIPPED (DMOC_NL_CORPUS unset and no ../shared/nl); only the vendored tests/data/nl files were tested"
fi
